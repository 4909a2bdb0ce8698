"""Every default of the transfer chain, in one place.

The command line, the TOML configuration, the Python API and the paper's experiments
all read these; change a default here and it changes everywhere.
"""

from __future__ import annotations

from typing import Any

#: Half-width (rad) of the babbling box around the robot home posture (the paper gives
#: none: README "Where we deviate" 20).
BABBLE_SPREAD = 0.6
#: Babbling samples simulated by default.
BABBLE_SAMPLES = 5000

#: LPA hyper-parameters (the paper's c_min and n_min; 3 EM initialisations, which the
#: experiments showed to be worth their cost).
LPA_PARAMS: dict[str, Any] = {"n_min": 15, "c_min": 0.005, "n_init": 3}

#: DMP hyper-parameters of the user's chain: the basis count measured per skill (the
#: smallest that reproduces the transferred joints to 1e-3 rad: a 3 s letter needs ~50,
#: a 20 s clip several hundred) and the derivatives of the fit from a quintic spline on a
#: 4x finer grid (finite differences at a 30 Hz mocap rate miss a wave's accelerations by
#: a few per cent, ~1e-2 rad of rollout error at worst whatever the count; measured by
#: bench/bench_dmp_long_clips.py). Deviations from the
#: paper, which gives neither (skills/dmp.py; README "Where we deviate" 15);
#: PAPER_DMP_PARAMS is its fixed form.
DMP_PARAMS: dict[str, Any] = {"n_basis": "auto", "derivatives": "spline", "oversample": 4}
#: The DMP of the paper's reproduction: 50 basis functions, finite differences.
PAPER_DMP_PARAMS: dict[str, Any] = {"n_basis": 50, "derivatives": "gradient", "oversample": 1}

#: Re-timing of the demonstrations of one skill before the multi-demonstration DMP fit
#: ("dtw": onto the first by dynamic time warping; "none": the paper's variant; README
#: "Where we deviate" 8).
TIME_ALIGNMENT = "dtw"

#: Workspace alignment's rough-alignment mode (see WorkspaceAlignment; "full" is the
#: paper's Eq. (2): README "Where we deviate" 3).
ALIGNMENT_MODE = "translation"
#: Form of T_aux: "similarity" keeps the demonstration's shape (deviation 4 from the
#: paper's general affine fit, "affine", which the paper reproduction keeps); its scale
#: from the ratio of the point clouds' spreads ("spread"; or least squares, "lsq").
AUX_TRANSFORM = "similarity"
AUX_SCALE = "spread"
#: The skill's size on the robot (correspondence/sizing.py): "fit" keeps the arms'
#: relative size unless the babbled region cannot hold the demonstrations, then shrinks
#: it until it does (deviation 14: the paper's is "arms", T_aux's scale as it is).
SKILL_SIZE = "fit"
#: The paper's T_aux (Section 4.2), used by `lpalfd reproduce`.
PAPER_AUX_TRANSFORM = "affine"

#: A demonstration point farther than this (m, teacher frame) from every babbled sample,
#: and than three times the babbling's spacing, is outside the babbled region.
OUTSIDE_TOLERANCE = 0.02

#: Tolerance (m) of the teacher IK that gives the corresponding teacher postures.
CORRESPONDENCE_IK_TOL = 1e-5
#: Tolerance (m) of the teacher IK that traces task-space demonstrations.
TRACE_IK_TOL = 1e-6

#: Fraction of correspondences held out to estimate the mapping error, and whether the
#: final model is refitted on all of them.
HOLDOUT = 0.1
REFIT = True

#: Babbled samples embedded in a saved model (workspace checks, the learned forward model
#: of the error estimate and the refinement).
MODEL_WORKSPACE_SAMPLES = 50_000

#: Drop the babbling's gross outliers before fitting (kinematics.learned.find_outliers:
#: a residual beyond 10 noise sigmas and 1 cm; nothing is dropped on clean or
#: Gaussian-noise babbling). A deviation from the paper, which fits every sample (README
#: "Where we deviate" 17).
DROP_OUTLIERS = True

#: Refine the LPA's joint trajectories on the robot's own babbling (deviation 5 from the
#: paper, which stops at LPA; ``False`` is the paper's variant).
REFINE = True
#: Warn when the estimated mean task-space error of a transfer exceeds this (m).
ERROR_THRESHOLD = 0.01

#: Cross-validation grid of ``fit --tune``.
TUNE_N_MIN = (8, 12, 15, 20, 30, 50)
TUNE_CV = 3

#: Sampling period (s) of the paper's letters.
LETTER_DT = 0.01
#: Letter height in the human frame (m; the paper gives none: README "Where we deviate" 9).
LETTER_SIZE = 0.2

#: What a skill reproduces (``[fit] task``, issue 27): "auto" = the hand's pose where the
#: babbling and every demonstration carry an orientation, its position elsewhere (the
#: paper's).
TASK = "auto"
