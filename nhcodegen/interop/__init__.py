"""The generated functions in the tools control engineers use: CasADi (``casadi.Function`` of every
generated function, for Opti and NLP solvers) and python-control (the plant as a
``control.NonlinearIOSystem`` and its linearization). Neither imports sympy."""
