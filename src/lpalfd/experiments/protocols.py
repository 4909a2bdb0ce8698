"""The protocols of the reproduction: the paper's method as printed, and ours.

``lpalfd reproduce`` runs Fig. 14 and Table 2 under each protocol, side by side, on the
same human demonstrations and the same babbling (one babbling per robot, run and size,
shared by every protocol; the alignment, the correspondences, the PA / LPA fits and the
IK traces are shared too when two protocols have the same ``T_aux``):

* ``paper`` — everything as printed where it works: the DMP of Eq. (16) (no spatial
  scaling), the demonstrations fitted as they are (no re-timing), the affine ``T_aux``
  of Section 4.2, the printed posture matrices (the Meka's as printed; the PR2's with
  its elbow entry flipped, README "Where we deviate" 1: the printed one cannot hold for
  both robots), no refinement. LPA keeps our split criterion (the RMS of the cluster
  residuals, README deviation 2): with Eq. (5) as printed no cluster ever splits and
  LPA is PA, so "the paper's LPA" is not measurable as printed. The rough alignment is
  translation-only (deviation 3; Eq. (2) turned and rescaled the letters by the babbling
  cloud's shape). What the paper does not give is read the same way in every protocol
  (:class:`~lpalfd.experiments.runner.ExperimentConfig`): letters 0.2 m tall, placed once
  (deviation 9), babbling ``home +- 0.6 rad`` (20), encoding error against the letter
  (21), letters shared by the runs (22); ``lpalfd reproduce sensitivity`` measures the
  other readings.
* ``ours`` — lpalfd's defaults (:mod:`lpalfd.transfer.defaults`): DTW re-timing before
  the DMP fit (deviation 8), and the refinement step (LPA + refinement on the forward
  model learned from the babbling, :func:`lpalfd.transfer.refine.refine_trajectory`;
  not the paper's method, reported as its own row ``lpa+refine`` next to plain LPA).
  ``T_aux`` is the paper's affine fit, not the users' default similarity: measured on
  the paper's humanoid routes (N = 10,000, 2 runs, 26 letters, LPA mapping error) the
  similarity is worse on the Meka, where every Table 2 route ends (1.09 vs 1.05 mm,
  4 %), better on the PR2 (2.04 vs 2.49 mm); with the affine fit in both protocols the
  alignment, correspondences, fits and IK traces are shared, which halves the cost of
  the two-protocol sweep. See docs/reproducing-the-paper.md "Protocols".
* ``0.1`` — lpalfd 0.1's defaults (span-scaled DMP, DTW, affine ``T_aux``, no
  refinement): the one protocol of ``reproduce`` before the two-protocol report, kept
  to compare numbers across versions (``--protocols 0.1``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lpalfd.exceptions import ConfigError
from lpalfd.transfer import defaults

__all__ = ["DEFAULT_PROTOCOLS", "PROTOCOLS", "Protocol", "get_protocols"]


@dataclass(frozen=True)
class Protocol:
    """How one protocol runs the chain after the babbling.

    Attributes
    ----------
    name : str
        ``"paper"``, ``"ours"`` or ``"0.1"``.
    title : str
        Shown in the report.
    dmp_params : dict
        DMP parameters (over :data:`lpalfd.transfer.defaults.DMP_PARAMS`).
    time_alignment : {"none", "dtw"}
        Re-timing of a letter's demonstrations before the DMP fit.
    aux_transform : {"affine", "similarity"}
        Form of ``T_aux`` in the workspace alignment.
    refine : bool
        Also score LPA + refinement (the ``lpa+refine`` method).
    """

    name: str
    title: str
    dmp_params: dict[str, Any] = field(default_factory=dict)
    time_alignment: str = "none"
    aux_transform: str = defaults.PAPER_AUX_TRANSFORM
    refine: bool = False

    @property
    def encoding(self) -> tuple[str, tuple[tuple[str, Any], ...]]:
        """What the encoding depends on (protocols with equal keys share DMP fits)."""
        return self.time_alignment, tuple(sorted(self.dmp_params.items()))

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "title": self.title,
            "dmp_params": dict(self.dmp_params),
            "time_alignment": self.time_alignment,
            "aux_transform": self.aux_transform,
            "refine": self.refine,
            "lpa_split": "rms (ours; Eq. (5) as printed never splits)",
            "posture_mapping": "meka as printed; pr2 elbow entry flipped",
        }


PROTOCOLS: dict[str, Protocol] = {
    "paper": Protocol(
        "paper",
        "paper (Eq. 16, no re-timing, affine T_aux, no refinement)",
        dmp_params=defaults.PAPER_DMP_PARAMS | {"scaling": "none"},
        time_alignment="none",
        aux_transform=defaults.PAPER_AUX_TRANSFORM,
        refine=False,
    ),
    "ours": Protocol(
        "ours",
        "ours (lpalfd defaults: DTW re-timing, refinement row; affine T_aux)",
        # the paper's fixed DMP form: Table 2's encoding compares with the paper's
        dmp_params=dict(defaults.PAPER_DMP_PARAMS),
        time_alignment=defaults.TIME_ALIGNMENT,
        # Measured: the users' similarity is 4 % worse on the Meka (where Table 2 ends),
        # 18 % better on the PR2; affine shares the fits with "paper" (module docstring).
        aux_transform=defaults.PAPER_AUX_TRANSFORM,
        refine=defaults.REFINE,
    ),
    "0.1": Protocol(
        "0.1",
        "lpalfd 0.1 defaults (span DMP, DTW, affine T_aux)",
        dmp_params=defaults.PAPER_DMP_PARAMS | {"scaling": "span"},
        time_alignment="dtw",
        aux_transform=defaults.PAPER_AUX_TRANSFORM,
        refine=False,
    ),
}
DEFAULT_PROTOCOLS = ("paper", "ours")


def get_protocols(names: tuple[str, ...] | list[str]) -> list[Protocol]:
    """The protocols of these names, in order (ConfigError for an unknown one)."""
    bad = [n for n in names if n not in PROTOCOLS]
    if bad or not names:
        raise ConfigError(f"protocols must be among {list(PROTOCOLS)}, got {list(names)}")
    return [PROTOCOLS[n] for n in dict.fromkeys(names)]
