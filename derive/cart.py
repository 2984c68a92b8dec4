"""cart: our own differential-drive robot, from its URDF (derive/urdf/cart.urdf; nhcodegen/model/urdf.py).

The lidar, IMU, camera and two caster links merge into the chassis (base_link); the wheel axes,
written rpy="-1.57 0 0", are taken as horizontal. Unknown: every mass, centre of mass and inertia
(the defaults); the geometry (wheel radius, track) is known. Two controllers from the library:
Kanayama's (the default) and the paper's adaptive law with the projection (47).
"""

from pathlib import Path

from nhcodegen.control import library
from nhcodegen.model import Robot

robot = Robot.from_urdf(Path(__file__).parent / "urdf" / "cart.urdf", name="cart")
controller = library.kanayama(robot, gains={"K1": 2.0, "K3": 3.0, "gamma": 2.0, "lambda": 1.0})
controllers = [controller, library.paper(robot, gains={"K1": 2.0, "K3": 3.0, "gamma": 2.0, "lambda": 1.0})]
