"""The generated functions in the tools control engineers use: python-control (the plant as a
``control.NonlinearIOSystem`` and its linearization). Above the runtime (it wraps ``nhcodegen.load``);
the CasADi ``Function`` of every generated function is ``nhcodegen.load(robot).casadi(name)``
(nhcodegen.runtime.casadi_functions). Neither imports sympy."""
