"""Vehicle presets: the paper's vehicle (the default), a Crazyflie 2.x and an AscTec Hummingbird.

Each :class:`VehiclePreset` carries the rigid-body and rotor parameters (:class:`QuadParams`) and
the vehicle's published motor time constant and aerodynamic coefficients, to switch on with
``preset.rotor`` and ``preset.aero`` (the presets do not switch any effect on by themselves).
The values are RotorPy's parameter files [1]_ [2]_ of the pinned version (rotorpy 3.0.0, the
``rotorpy`` extra), which cite their sources, except where a value is not physical (below).  The paper's vehicle flies the paper's "+" layout; the two real
vehicles are "x" frames, as in RotorPy's files: ``rotor_pos`` = ``d (+-0.7071, +-0.7071, 0)``
(rotor 1 front left, 2 front right, 3 rear right, 4 rear left) and ``rotor_directions`` =
``(1, -1, 1, -1)``, which is flatctl's ``layout="x"`` (:mod:`flatctl.vehicle.params`) with
``L = d``, the distance from the centre of mass to each rotor (roll and pitch arms
``L / sqrt(2)``).  ``preset.params.replace(layout="+")`` gives the same vehicle on the "+" layout.

Crazyflie 2.x (RotorPy ``crazyflie_params.py``; sources cited there: Bitcraze's propeller RPM and
thrust measurements; Förster 2015 [3]_):

* "x" layout (``rotor_pos``, ``rotor_directions``); m = 0.03 kg, L = 0.043 m, k_F = 2.3e-8 N s^2/rad^2 ("inferred from 14.5 g thrust at 2500 rad/s"),
  k_M = 7.8e-10 N m s^2/rad^2, rotor speeds in [0, 2500] rad/s;
* inertia: RotorPy's (1.43e-5, 1.43e-5, 2.89e-5) kg m^2 has J_z > J_x + J_y, which no rigid body
  has (:class:`QuadParams` rejects it); flatctl takes the diagonal of Förster's identified inertia
  tensor, (16.571710e-6, 16.655602e-6, 29.261652e-6) kg m^2 [3]_, the values of the Crazyflie
  firmware's Lee controller (``src/modules/src/controller/controller_lee.c``) [4]_;
* tau_m = 0.072 s (RotorPy pull request #35, after Eschmann et al. [5]_; earlier RotorPy: 0.005 s);
* aerodynamics: k_d = 10.2506e-7, k_z = 7.553e-7 kg/rad, c_D = 0, k_h = 0, k_flap = 0
  (RotorPy notes its drag values are "mostly made up").

AscTec Hummingbird (RotorPy 3.0.0 ``hummingbird_params.py``; sources cited there):

* "x" layout (``rotor_pos``, ``rotor_directions``); m = 0.5 kg, L = 0.17 m, J = (3.65e-3, 3.68e-3, 7.03e-3) kg m^2, k_F = 5.57e-6 N s^2/rad^2,
  k_M = 1.36e-7 N m s^2/rad^2, rotor speeds in [0, 1500] rad/s;
* tau_m = 0.005 s; ``motor_noise_std`` = 0 rad/s (RotorPy 3.0.0; older RotorPy files had 50 rad/s);
* aerodynamics: c_D = (0.5e-2, 0.5e-2, 1e-2) kg/m, k_d = 1.19e-4, k_z = 2.32e-4 kg/rad
  (RotorPy: "an order of magnitude smaller because 10^-3 was too large"), k_h = 3.39e-3 kg/m
  (translational lift; older RotorPy files had 0), k_flap = 0.

References
----------
.. [1] S. Folk et al., RotorPy, ``rotorpy/vehicles/crazyflie_params.py``,
   https://github.com/spencerfolk/rotorpy
.. [2] RotorPy 3.0.0 (PyPI ``rotorpy==3.0.0``), ``rotorpy/vehicles/hummingbird_params.py``.
.. [3] J. Förster, "System Identification of the Crazyflie 2.0 Nano Quadrocopter", BSc thesis,
   ETH Zurich, 2015.
.. [4] Bitcraze, crazyflie-firmware, ``src/modules/src/controller/controller_lee.c`` (W. Hönig).
.. [5] J. Eschmann, D. Albani, G. Loianno, "Data-Driven System Identification of Quadrotors
   Subject to Motor Delays", arXiv:2404.07837 (2024); RotorPy pull request #35.
.. [6] El Asslouj and Rastgoftar, Table I (the paper's vehicle).
"""

from __future__ import annotations

from dataclasses import dataclass

from .aero import Aerodynamics
from .motors import RotorDynamics
from .params import QuadParams

__all__ = ["CRAZYFLIE_2X", "HUMMINGBIRD", "PAPER_VEHICLE", "VEHICLES", "VehiclePreset"]


@dataclass(frozen=True)
class VehiclePreset:
    """A named vehicle: its parameters and its published rotor lag and aerodynamics.

    Attributes
    ----------
    name : str
    description : str
    params : QuadParams
    tau_m : float or None
        Published motor time constant [s] (None: not published).
    aerodynamics : Aerodynamics or None
        Published coefficients (None: not published).
    motor_noise_std : float
        The source's motor speed noise [rad/s] (for reference; off unless asked for).
    source : str
        Where the values come from (see the module docstring).
    """

    name: str
    description: str
    params: QuadParams
    tau_m: float | None = None
    aerodynamics: Aerodynamics | None = None
    motor_noise_std: float = 0.0
    source: str = ""

    @property
    def rotor(self) -> RotorDynamics:
        """The published rotor lag (no noise); ValueError if the vehicle has none."""
        if self.tau_m is None:
            raise ValueError(f"the {self.name} vehicle has no published motor time constant; give tau_m")
        return RotorDynamics(tau_m=self.tau_m)

    @property
    def aero(self) -> Aerodynamics:
        """The published aerodynamic coefficients; ValueError if the vehicle has none."""
        if self.aerodynamics is None:
            raise ValueError(f"the {self.name} vehicle has no published aerodynamic coefficients; give them")
        return self.aerodynamics


PAPER_VEHICLE = VehiclePreset(
    "paper",
    "the paper's Table I quadcopter (flatctl's s_max = 300 rad/s)",
    QuadParams(),
    source="El Asslouj and Rastgoftar, Table I; s_max is flatctl's choice",
)

CRAZYFLIE_2X = VehiclePreset(
    "crazyflie",
    "Bitcraze Crazyflie 2.x (RotorPy's parameters, Förster's inertia)",
    QuadParams(
        m=0.03,
        L=0.043,
        J_x=16.571710e-6,
        J_y=16.655602e-6,
        J_z=29.261652e-6,
        k_F=2.3e-08,
        k_M=7.8e-10,
        s_max=2500.0,
        layout="x",
    ),
    tau_m=0.072,
    aerodynamics=Aerodynamics(c_D=(0.0, 0.0, 0.0), k_d=10.2506e-07, k_z=7.553e-07, k_h=0.0, k_flap=0.0),
    motor_noise_std=0.0,
    source="RotorPy rotorpy/vehicles/crazyflie_params.py (tau_m of PR #35); J: Förster 2015 via crazyflie-firmware",
)

HUMMINGBIRD = VehiclePreset(
    "hummingbird",
    "AscTec Hummingbird (RotorPy's parameters)",
    QuadParams(
        m=0.5, L=0.17, J_x=3.65e-3, J_y=3.68e-3, J_z=7.03e-3, k_F=5.57e-06, k_M=1.36e-07, s_max=1500.0, layout="x"
    ),
    tau_m=0.005,
    aerodynamics=Aerodynamics(c_D=(0.5e-2, 0.5e-2, 1e-2), k_d=1.19e-04, k_z=2.32e-04, k_h=3.39e-03, k_flap=0.0),
    motor_noise_std=0.0,
    source="RotorPy 3.0.0 rotorpy/vehicles/hummingbird_params.py",
)

#: The presets by name (``flatctl simulate --vehicle NAME``).
VEHICLES = {v.name: v for v in (PAPER_VEHICLE, CRAZYFLIE_2X, HUMMINGBIRD)}
