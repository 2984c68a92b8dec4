<!--
  The robot of Fukao et al. (2000) Section IV as a MuJoCo model, for `[plant] kind = "mujoco"`.

  Section IV's parameters (derive/diffdrive.py): axle half-length b = 0.75 m, centre of mass d = 0.3 m
  ahead of the axle's midpoint P0, wheel radius r = 0.15 m, body m_c = 30 kg and I_c = 15.625 kg m^2
  about the vertical through its centre of mass, each wheel m_w = 1 kg, I_w = 0.005 kg m^2 about its
  axle and I_m = 0.0025 kg m^2 about a diameter.

  Joint names are the module's coordinates (Q_NAMES) and actuator names its inputs (TAU_NAMES): the
  chassis slides on x and y, turns about the vertical through P0 (phi) and is free in height (z, not
  a coordinate of the model: the wheels rest on the ground by contact); each wheel turns on its axle.
  Wheels touch the ground as spheres of radius r (a cylinder touches the plane at the two edges of its
  tread, and friction there resists turning); the caster is a frictionless sphere that only carries
  weight. Contact settings (timestep, solref, friction) come from the scenario's [plant] table.
-->
<mujoco model="diffdrive">
  <compiler angle="radian"/>
  <option timestep="0.0001" integrator="Euler"/>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1"/>
    <body name="chassis" pos="0 0 0.15">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="phi" type="hinge" axis="0 0 1"/>
      <inertial pos="0.3 0 0" mass="30" diaginertia="8 8 15.625"/>
      <body name="caster" pos="0.6 0 -0.1">
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
        <geom name="caster" type="sphere" size="0.05" contype="1" conaffinity="1" condim="1" friction="0 0 0"/>
      </body>
      <body name="wheel_r" pos="0 -0.75 0">
        <joint name="theta_r" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.0025 0.005 0.0025"/>
        <geom name="wheel_r" type="sphere" size="0.15" condim="3" friction="2 0 0"/>
      </body>
      <body name="wheel_l" pos="0 0.75 0">
        <joint name="theta_l" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.0025 0.005 0.0025"/>
        <geom name="wheel_l" type="sphere" size="0.15" condim="3" friction="2 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau_r" joint="theta_r" gear="1"/>
    <motor name="tau_l" joint="theta_l" gear="1"/>
  </actuator>
</mujoco>
