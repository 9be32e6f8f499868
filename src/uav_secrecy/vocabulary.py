"""The package's vocabulary: every named choice and shared default, defined once.

The CLI's ``click.Choice`` lists, the study specs and the library's validation all take their values
from here, so a new scheme, mode or back end is added in one place. This module imports nothing (the
CLI imports it at start-up).

Example
-------
>>> from uav_secrecy.vocabulary import SCHEMES, EAVESDROPPER_MODES
>>> SCHEMES[0], EAVESDROPPER_MODES
('proposed', ('non-colluding', 'colluding'))
"""

from __future__ import annotations

__all__ = [
    "DEFAULT_2D_ALTITUDE_M",
    "DEFAULT_INIT",
    "DEFAULT_METHOD",
    "EAVESDROPPER_MODES",
    "INIT_CHOICES",
    "METHODS",
    "PRESETS",
    "JAMMER_SCHEMES",
    "SCHEMES",
    "SCHEME_LABELS",
    "TRAJECTORY_SCHEMES",
]

#: Eavesdropper types of Section II: Type I (eq. (9), max over j) and Type II (eq. (11), MRC sum).
EAVESDROPPER_MODES: tuple[str, ...] = ("non-colluding", "colluding")

#: Mobile schemes of Section V: the proposed 3D design and the three benchmarks.
SCHEMES: tuple[str, ...] = ("proposed", "2d", "fhf-adaptive", "fhf-constant")

#: Schemes whose trajectory is optimised (the AO loop runs; ``init`` and ``method`` apply).
TRAJECTORY_SCHEMES: tuple[str, ...] = ("proposed", "2d")

#: Schemes with a cooperative jammer (``[jammer]``): everything optimised, and the two benchmarks whose jammer flies a
#: fixed path (the transmitter's part optimised as in ``proposed``).
JAMMER_SCHEMES: tuple[str, ...] = ("proposed", "jammer-hover", "jammer-straight")

#: One-line description of each scheme (figures, reports).
SCHEME_LABELS: dict[str, str] = {
    "proposed": "3D trajectory, adaptive power (proposed)",
    "2d": "2D trajectory, adaptive power",
    "fhf-adaptive": "Fly-hover-fly, adaptive power",
    "fhf-constant": "Fly-hover-fly, constant power",
    "jammer-hover": "Jammer hovers over the strongest eavesdropper, constant power",
    "jammer-straight": "Jammer on the straight line, adaptive power",
}

#: Initial trajectories of the AO: ``multistart`` (fly-hover-fly plus fly-hover-fly to each peak of the
#: quasi-stationary rate map, the best plan kept), ``fhf`` (Remark 1, the paper's start), ``global``
#: (the DP start), ``best`` (the better of fhf and global).
INIT_CHOICES: tuple[str, ...] = ("multistart", "fhf", "global", "best")
DEFAULT_INIT = "multistart"

#: SCA back ends shipped with the package (``solve_mobile(method=...)``, ``--method``).
METHODS: tuple[str, ...] = ("fast", "reference")
DEFAULT_METHOD = "fast"

#: Altitude of the "2d" benchmark scheme (Section V: z = 200 m).
DEFAULT_2D_ALTITUDE_M = 200.0

#: Built-in scenarios (``src/uav_secrecy/presets/<name>.toml``).
PRESETS: tuple[str, ...] = ("paper", "paper-50db", "paper-jammer")
