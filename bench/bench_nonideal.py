"""Issue 24 measured: the chain on robots that are not their URDF, babbling as recorded.

A "realistic" robot is built from each public arm (Panda, UR5, xArm7 of
``bench/public_arms.py``; pinocchio on the URDF is the oracle) by perturbing it the
way a real one differs from its vendor's URDF:

* **joint compliance**: each active joint deflects by ``c * tau_g(q)`` (pinocchio's
  gravity torque at that posture), ``c`` set so that the tip droops by ``--droop`` mm
  on average over the babbled box (default 3; the issue's range 1-5);
* **calibration errors**: every joint placement's translation (the link lengths) scaled
  by ``1 +- U(0.5, 2) %``, and an encoder offset of ``+-0.5 deg`` on every active joint;
* the measured positions with Gaussian noise (``--noise``, default 1 mm), and per case
  1 % **outliers** of 5-20 cm, and **bad rows** (0.5 % NaN, 0.5 % duplicated, 1 %
  dropped).

The babbling is written as the CSV a user has (``t``, joints, ``x, y, z``; NaN rows
read with ``drop_invalid``), and fitted through :func:`lpalfd.teach.workflow.fit_model`
(the CLI's code; the time stamps passed when the chain reads them). Cases:

=========  =====================================================================
rand       independent random postures (what ``simulate-babbling`` makes), home
           +- 0.6 rad in the limits; no time column
rand+out   the same + 1 % outliers + bad rows
walk100    a smooth random walk (joint speeds about 0.8 rad/s rms) sampled at 100 Hz,
           the position stream 20 ms behind the joints, + bad rows; 4 N samples
           (N of them at 100 Hz, N / 100 s, do not cover the box)
walk10     the same at 10 Hz, N samples
walk100/0  the 100 Hz walk without lag (the region check's false alarm)
=========  =====================================================================

Columns (mm, mean over the 200 samples of a 0.12 m LASA GShape placed as
``bench_user_chain.py`` does; the **true** error is the non-ideal robot's tool point at
the chain's joints vs the target path): ``LPA`` the LPA's joints and ``est`` the chain's
estimate of it; ``+ref`` refined and ``est``; ``roll`` the refined skill's DMP rollout;
``L-IK`` IK on the learned forward model (``learned_ik_baseline``); ``GP`` IK on a
scikit-learn Gaussian-process forward model of the same rows (RBF + white kernel,
hyperparameters fitted on 800 of them, at most 5,000 rows); ``URDF`` IK on the vendor URDF; ``lag`` the
lag the chain found (ms; ``-`` none); ``out`` the gross outliers ``fit`` dropped and
reported; ``W-L`` / ``W-R`` the warnings of the LPA / refined transfer: ``W`` estimated
miss above the 10 mm threshold, ``r`` samples not reachable within the babbled joint
ranges, ``o`` "outside the babbled region" / estimate unreliable, ``-`` none. ``!`` marks a missed target of the issue (est: within 30 % or 0.3 mm of the
truth and never below 0.8x; refined <= 0.3 mm on rand; a warning whenever the truth
exceeds the 10 mm threshold).

Measured (``--quick``, seed 0, shared 2-core machine; 5 min). Before issue 24's changes
(lpalfd at 9f92d69: no time stamps read, random hold-outs, nearest-gap region unit; an
earlier layout of the table, without the ``out`` column and with one warning flag)::

    N = 2000, noise 1.0 mm, seed 0; errors in mm through the non-ideal robot
    arm    case       |     LPA     est  |    +ref     est     roll |    L-IK      GP    URDF |   lag W | fit s
    -----------------------------------------------------------------------------------------------------------
    panda  rand       |    3.86    3.80  |   0.354!  0.275!   0.358 |   0.381   0.312    9.11 |     -   |   1.2
    panda  rand+out   |    2.77    3.69! |   1.045!  2.070!   1.047 |   2.065   2.166    9.11 |     -   |   1.2
    panda  walk100    |   98.12  220.08! |  72.486  58.834   73.943 |  43.260  19.934    9.22 |     - W |   3.3
    panda  walk10     |   15.88   15.87  |   4.689   3.556!   4.689 |   4.800   4.556    9.29 |     - W |   1.5
    panda  walk100/0  |   48.99   49.01  |   3.617   3.590    3.617 |   3.606   3.692    9.22 |     - W |   5.0
    ur5    rand       |    6.51    6.43  |   0.222   0.218    0.232 |   0.186   0.189   14.53 |     -   |   6.0
    ur5    rand+out   |    7.33    8.02  |   1.302!  1.627    1.302 |   1.226   1.282   14.52 |     -   |   8.2
    ur5    walk100    |  135.08  110.11  |  39.939  22.163!  39.917 |  38.874   8.218   14.47 |     - W |   3.4
    ur5    walk10     |   18.12   17.21  |  12.687   7.526!! 12.682 |  13.456   3.535   14.49 |     -   |   2.0
    ur5    walk100/0  |   29.94   29.92  |   0.237   0.199    0.238 |   0.175   0.164   14.47 |     - W |   1.8
    xarm7  rand       |   12.07   11.99  |   0.239   0.177!   0.242 |   0.257   0.286    6.76 |     -   |   1.8
    xarm7  rand+out   |   12.67   12.55  |   0.942!  1.317!   0.943 |   1.300   1.186    6.75 |     -   |   2.6
    xarm7  walk100    |   96.80  163.12! |  33.004  19.110!  33.181 |  32.782   4.846    7.03 |     - W |   5.2
    xarm7  walk10     |   17.22   17.98  |   2.811   1.523!   2.812 |   2.193   1.740    6.91 |     -   |   2.4
    xarm7  walk100/0  |   53.13   53.04  |   0.117   0.128    0.121 |   0.092   0.216    7.02 |     - o |   4.6
    robots: panda droop 3.0 mm, calibration 9.5 mm; ur5 droop 3.0 mm, calibration 13.2 mm; xarm7 droop 3.0 mm, calibration 7.7 mm

After (lpalfd at the ``recording`` branch: lag estimated and re-paired, blocked hold-outs
and the estimate's floor, the recording's region unit, gross outliers dropped), same
command::

    N = 2000, noise 1.0 mm, seed 0; errors in mm through the non-ideal robot
    arm    case       out |     LPA     est  |    +ref     est     roll |    L-IK      GP    URDF |   lag W-L W-R | fit s
    ---------------------------------------------------------------------------------------------------------------------
    panda  rand         0 |    3.86    3.80  |   0.354!  0.275!   0.358 |   0.381   0.312    9.11 |     -   -   - |   3.7
    panda  rand+out    20 |    3.75    3.68  |   0.357!  0.279!   0.361 |   0.367   2.183    9.12 |     -   -   - |   4.5
    panda  walk100      0 |   15.12   15.20  |   3.589   3.751    3.589 |   3.536  19.725    9.22 |  20.1   W   r |   9.8
    panda  walk10       0 |    8.92    8.82  |   2.737   2.598    2.742 |   2.707   4.557    9.29 |  19.9   -   r |   3.7
    panda  walk100/0    0 |   48.99   49.03  |   3.617   3.802    3.617 |   3.606   3.692    9.22 |   0.1   W   r |   4.9
    ur5    rand         0 |    6.51    6.43  |   0.222   0.218    0.232 |   0.186   0.189   14.53 |     -   -   - |   2.9
    ur5    rand+out    20 |    6.71    6.77  |   0.245   0.218    0.254 |   0.209   1.285   14.52 |     -   -   - |   1.8
    ur5    walk100      0 |   35.30   35.35  |   0.451   0.879!   0.452 |   0.149   8.216   14.47 |  20.2   W   r |   7.0
    ur5    walk10       1 |   16.07   16.16  |   0.694   0.734    0.700 |   0.706   3.530   14.50 |  19.8   W   - |   3.8
    ur5    walk100/0    0 |   29.94   29.94  |   0.237   0.683!   0.238 |   0.175   0.164   14.47 |   0.2   W   r |   6.0
    xarm7  rand         0 |   12.07   11.99  |   0.239   0.177!   0.242 |   0.257   0.286    6.76 |     -   W   - |   2.1
    xarm7  rand+out    20 |   10.24   10.24  |   0.242   0.182!   0.242 |   0.246   1.187    6.75 |     -   W   - |   2.6
    xarm7  walk100      0 |   70.29   70.51  |   2.008   2.284    2.004 |   0.103   5.056    7.02 |  20.1  Wo   r |   6.4
    xarm7  walk10       0 |   14.41   14.42  |   0.242   0.439    0.246 |   0.281   1.741    6.91 |  20.0   W   - |   2.8
    xarm7  walk100/0    0 |   53.13   53.05  |   0.117   0.580!   0.121 |   0.092   0.216    7.02 |   0.1   W   - |   5.5
    robots: panda droop 3.0 mm, calibration 9.5 mm; ur5 droop 3.0 mm, calibration 13.2 mm; xarm7 droop 3.0 mm, calibration 7.7 mm

At N = 5,000 (``python bench/bench_nonideal.py``, 12 min), before::

    N = 5000, noise 1.0 mm, seed 0; errors in mm through the non-ideal robot
    arm    case       out |     LPA     est  |    +ref     est     roll |    L-IK      GP    URDF |   lag W-L W-R | fit s
    ---------------------------------------------------------------------------------------------------------------------
    panda  rand         0 |    4.66    4.54  |   0.218   0.174!   0.221 |   0.259   0.268    9.13 |     -   -   - |   3.5
    panda  rand+out     0 |    8.24    8.70  |   0.850!  1.350!   0.850 |   0.971   1.506    9.13 |     -   -   - |   4.1
    panda  walk100      0 |  102.66  122.24  |  27.264  11.697!  27.251 |  27.384   4.312    9.30 |     -  Wo Wro |  12.7
    panda  walk10       0 |    4.53    5.85  |   2.794   3.320    2.787 |   2.244   2.679    9.12 |     -   -   - |   3.4
    panda  walk100/0    0 |   45.51   45.48  |   2.775   2.791    2.772 |   1.921   1.993    9.30 |     -  Wo  ro |  16.4
    ur5    rand         0 |    7.83    7.82  |   0.132   0.144    0.140 |   0.147   0.150   14.53 |     -   -   - |   3.6
    ur5    rand+out     0 |   12.76   12.73  |   0.545!  1.110!   0.551 |   0.778   1.155   14.53 |     -   W   - |   3.5
    ur5    walk100      0 |   94.71   95.61  |  17.678   8.018!! 17.670 |  26.210   4.276   14.26 |     -  Wo  ro |  22.9
    ur5    walk10       0 |   10.21    9.55 !|   1.730   1.414    1.732 |   1.711   2.560   14.49 |     -   -   - |   6.1
    ur5    walk100/0    0 |   13.14   13.16  |   0.228   0.242    0.229 |   0.066   0.175   14.26 |     -  Wo  ro |  15.8
    xarm7  rand         0 |    6.46    6.48  |   0.088   0.111    0.090 |   0.064   0.167    6.73 |     -   -   - |   6.7
    xarm7  rand+out     0 |    6.16    6.43  |   0.691!  0.867    0.695 |   0.710   0.466    6.73 |     -   -   - |   4.6
    xarm7  walk100      0 |   45.55   56.25  |  16.484   8.923!! 16.469 |  22.069   2.150    6.88 |     -  Wo  ro |  22.7
    xarm7  walk10       0 |    7.97    7.34  |   3.986   3.738    3.985 |   5.600   1.112    6.72 |     -   -   - |   4.7
    xarm7  walk100/0    0 |   19.79   19.78  |   0.622   0.627    0.620 |   0.052   0.115    6.88 |     -  Wo  ro |  21.6
    robots: panda droop 3.0 mm, calibration 9.5 mm; ur5 droop 3.0 mm, calibration 13.2 mm; xarm7 droop 3.0 mm, calibration 7.7 mm

and after::

    N = 5000, noise 1.0 mm, seed 0; errors in mm through the non-ideal robot
    arm    case       out |     LPA     est  |    +ref     est     roll |    L-IK      GP    URDF |   lag W-L W-R | fit s
    ---------------------------------------------------------------------------------------------------------------------
    panda  rand         0 |    4.66    4.54  |   0.218   0.174!   0.221 |   0.259   0.268    9.13 |     -   -   - |   3.9
    panda  rand+out    50 |    3.31    3.24  |   0.223   0.177!   0.225 |   0.264   1.388    9.12 |     -   -   - |   2.8
    panda  walk100      0 |   44.31   44.31  |   2.642   2.641    2.640 |   1.934   4.357    9.30 |  20.0   W   r |  12.4
    panda  walk10       3 |    3.16    3.26  |   0.449   0.379    0.454 |   0.366   2.673    9.12 |  19.8   -   - |   3.8
    panda  walk100/0    0 |   45.51   45.49  |   2.775   2.903    2.772 |   1.921   1.993    9.30 |   0.0   W   r |  11.3
    ur5    rand         0 |    7.83    7.82  |   0.132   0.144    0.140 |   0.147   0.150   14.53 |     -   -   - |   3.2
    ur5    rand+out    50 |    5.58    5.56  |   0.135   0.142    0.149 |   0.153   1.160   14.54 |     -   -   - |   5.2
    ur5    walk100      0 |   29.08   29.10  |   0.799   0.877    0.798 |   0.061   4.280   14.26 |  20.0   W   r |  26.8
    ur5    walk10       7 |    6.07    6.05  |   0.455   0.396    0.457 |   0.420   2.559   14.49 |  19.9   -   - |   8.3
    ur5    walk100/0    0 |   13.14   13.16  |   0.228   0.469    0.229 |   0.066   0.175   14.26 |   0.0   W   r |  26.5
    xarm7  rand         0 |    6.46    6.48  |   0.088   0.111    0.090 |   0.064   0.167    6.73 |     -   -   - |   8.0
    xarm7  rand+out    50 |    9.26    9.21  |   0.095   0.114    0.097 |   0.063   0.463    6.73 |     -   -   - |   8.0
    xarm7  walk100      0 |   16.97   16.97  |   0.466   0.470    0.465 |   0.054   2.149    6.88 |  20.0   W   r |  39.4
    xarm7  walk10       4 |    4.00    4.39  |   0.133   1.631!   0.133 |   0.135   1.108    6.72 |  19.8   -   - |  11.8
    xarm7  walk100/0    0 |   19.79   19.78  |   0.622   0.794    0.620 |   0.052   0.115    6.88 |   0.0   W   r |  39.8
    robots: panda droop 3.0 mm, calibration 9.5 mm; ur5 droop 3.0 mm, calibration 13.2 mm; xarm7 droop 3.0 mm, calibration 7.7 mm

What changed: with the lag re-paired the 100 Hz walks go from 16-27 mm (estimate
0.4-0.5x the truth, no warning on two arms) to 0.5-2.6 mm, the 10 Hz walks from 1.7-4.0
to 0.1-0.5 mm, better than the GP peer everywhere (which sees the lag); 1 % outliers
no longer move the refined error (all 50 found); the lag-free walks lose their
"outside the babbled region" warning.

Then (the ``walk`` branch, same command; the walk rows re-run after the "fit" size went
back to the one-step unit for the Franka bag: identical): the workspace alignment of a
recording is fitted on one row
per visited joint cell (``kinematics.learned.even_rows``: the Panda walk's centroid, where
the skill is put, lay 2.4 cm from a random babbling's and a third of the letter beyond
the babbled box's reach; ``bench/bench_walk_coverage.py``), the estimate's floor is kept
only beyond two standard errors of chance, and outliers at the joints' sharpest turns are
counted::

    N = 5000, noise 1.0 mm, seed 0; errors in mm through the non-ideal robot
    arm    case       out |     LPA     est  |    +ref     est     roll |    L-IK      GP    URDF |   lag W-L W-R | fit s
    ---------------------------------------------------------------------------------------------------------------------
    panda  rand         0 |    4.66    4.54  |   0.218   0.174!   0.221 |   0.259   0.268    9.13 |     -   -   - |   7.3
    panda  rand+out    50 |    3.31    3.24  |   0.223   0.177!   0.225 |   0.264   1.388    9.12 |     -   -   - |   7.3
    panda  walk100      0 |   34.32   34.29  |   0.112   0.141    0.112 |   0.130   2.745    9.24 |  20.0   W   - |  22.2
    panda  walk10       3 |    2.28    2.50  |   0.437   0.376    0.441 |   0.359   2.592    9.12 |  19.8   -   - |   9.2
    panda  walk100/0    0 |   24.42   24.39  |   0.115   0.144    0.115 |   0.132   0.221    9.24 |   0.0   W   - |  21.5
    ur5    rand         0 |    7.83    7.82  |   0.132   0.144    0.140 |   0.147   0.150   14.53 |     -   -   - |   5.5
    ur5    rand+out    50 |    5.58    5.56  |   0.135   0.142    0.149 |   0.153   1.160   14.54 |     -   -   - |   6.9
    ur5    walk100      0 |   32.32   32.33  |   0.051   0.072    0.052 |   0.054   3.935   14.48 |  20.0   W   - |  26.0
    ur5    walk10       7 |    3.56    3.40  |   0.448   0.385    0.451 |   0.414   2.489   14.55 |  19.9   -   - |   6.4
    ur5    walk100/0    0 |   27.28   27.29  |   0.054   0.071    0.054 |   0.059   0.145   14.48 |   0.0   W   - |  27.5
    xarm7  rand         0 |    6.46    6.48  |   0.088   0.111    0.090 |   0.064   0.167    6.73 |     -   -   - |   4.4
    xarm7  rand+out    50 |    9.26    9.21  |   0.095   0.114    0.097 |   0.063   0.463    6.73 |     -   -   - |   5.3
    xarm7  walk100      0 |   77.45   77.46  |   0.090   0.100    0.090 |   0.050   1.998    6.81 |  20.0   W   - |  21.7
    xarm7  walk10       4 |    8.33    8.32  |   0.125   0.270    0.126 |   0.132   1.046    6.74 |  19.8   -   - |   8.3
    xarm7  walk100/0    0 |   49.33   49.34  |   0.069   0.083    0.069 |   0.047   0.097    6.81 |   0.0   W   - |  15.4
    outliers of recordings within a sample of the joints' sharpest turns: panda walk10 3 of 3, ur5 walk10 3 of 7, xarm7 walk10 3 of 4
    robots: panda droop 3.0 mm, calibration 9.5 mm; ur5 droop 3.0 mm, calibration 13.2 mm; xarm7 droop 3.0 mm, calibration 7.7 mm

The 100 Hz walks 0.05-0.11 mm (the Panda's 2.64 -> 0.11), lag-free 0.05-0.12, the
10 Hz ones 0.13-0.45; the estimates 0.86-2.2x the truth on walks (the 10 Hz xArm7 12x ->
2.2x, 0.27 for 0.125 mm), never below 0.8x. Left: LPA alone is poor on walks (24-77 mm;
warned, ``W``) and the refinement does the work; the 10 Hz walks' 3-7 "outliers" are
mostly re-pairing errors where the benchmark's triangle waves turn back within a sample
(a real arm decelerates; 3 of each lie at the sharpest 1 % of turns, and the warning
says so); the rand rows' refined estimate is 0.80x on the Panda (0.174 for 0.218 mm,
within 0.3 mm).

Usage::

    python bench/bench_nonideal.py --quick           # N = 2000, 3 arms x 5 cases, minutes
    python bench/bench_nonideal.py                   # N = 5000
    python bench/bench_nonideal.py --arms ur5 --cases walk10 --noise 0.003
"""

from __future__ import annotations

import argparse
import inspect
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_user_chain import DT, Robot, _resample, _toml, letter_setup
from lpalfd.io.tables import write_csv
from lpalfd.kinematics.learned import BabbledArm
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach import workflow as tw
from lpalfd.transfer.refine import learned_ik_baseline
from lpalfd.transfer.skill import make_skill
from public_arms import ARMS, ArmSpec

HALF = 0.6  # babbling half-width (rad)
CASES = ("rand", "rand+out", "walk100", "walk10", "walk100/0")
THRESHOLD_MM = 10.0
WALK100_FACTOR = 4  # the 100 Hz walks record 4 N samples (see make_babbling)
GP_MAX = 5000  # samples of the GP peer (its cost is cubic)


class NonIdealRobot:
    """A public arm with compliance and calibration errors (pinocchio, perturbed).

    ``fk(q)``: the true tool point (base frame) when the encoders read ``q`` (N, 4).
    """

    def __init__(self, spec: ArmSpec, *, droop_m: float, seed: int) -> None:
        import pinocchio as pin

        self.spec = spec
        rng = np.random.default_rng(seed + 1000)
        model = pin.buildModelFromUrdf(spec.path)
        for j in range(1, model.njoints):  # link lengths: 0.5-2 % each, either sign
            s = rng.uniform(0.005, 0.02) * rng.choice([-1.0, 1.0])
            pl = model.jointPlacements[j]
            pl.translation = pl.translation * (1.0 + s)
            model.jointPlacements[j] = pl
        self.model, self.data = model, model.createData()
        self.offsets = np.deg2rad(0.5) * rng.choice([-1.0, 1.0], size=len(spec.active_joints))
        self._base = model.getFrameId(spec.base_link)
        self._tip = model.getFrameId(spec.tip_link)
        self._idx_q = [model.joints[model.getJointId(j)].idx_q for j in spec.active_joints]
        self._idx_v = [model.joints[model.getJointId(j)].idx_v for j in spec.active_joints]
        self.compliance = 0.0
        # compliance scaled so that the tip droops by droop_m on average over the box
        arm = spec.load()
        q = np.clip(spec.home + rng.uniform(-HALF, HALF, (200, 4)), arm.lower, arm.upper)
        stiff = self.fk(q)
        self.compliance = 1e-3
        droop = np.linalg.norm(self.fk(q) - stiff, axis=1).mean()
        self.compliance *= droop_m / droop
        self.droop_m = float(np.linalg.norm(self.fk(q) - stiff, axis=1).mean())
        self.calib_m = float(np.linalg.norm(stiff - spec.pin_fk(q), axis=1).mean())

    def fk(self, q: np.ndarray) -> np.ndarray:
        import pinocchio as pin

        qa = np.atleast_2d(q) + self.offsets
        full = self.spec.full_configuration(qa)
        out = np.empty((qa.shape[0], 3))
        for i, qf in enumerate(full):
            if self.compliance:
                tau = pin.computeGeneralizedGravity(self.model, self.data, qf)
                qf = qf.copy()
                qf[self._idx_q] -= self.compliance * tau[self._idx_v]
            pin.framesForwardKinematics(self.model, self.data, qf)
            b = self.data.oMf[self._base]
            out[i] = b.rotation.T @ (self.data.oMf[self._tip].translation - b.translation)
        return out


class GPArm(BabbledArm):
    """IK on a scikit-learn Gaussian process forward model (the peer): mean and its
    analytic gradient from the fitted kernel (constant * anisotropic RBF + white)."""

    def __init__(self, q: np.ndarray, x: np.ndarray, seed: int = 0) -> None:
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        super().__init__(q, x)
        n = q.shape[1]
        if q.shape[0] > GP_MAX:  # the exact GP is O(N^3): a random subset
            keep = np.random.default_rng(seed).permutation(q.shape[0])[:GP_MAX]
            q, x = q[keep], x[keep]
        sub = np.random.default_rng(seed).permutation(q.shape[0])[:800]
        kern = ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.ones(n), (1e-2, 1e2)) + WhiteKernel(
            1e-4, (1e-10, 1e-1)
        )
        self._ym, self._ys = x.mean(axis=0), x.std(axis=0)
        gp = GaussianProcessRegressor(kern, normalize_y=False, random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gp.fit(q[sub], (x[sub] - self._ym) / self._ys)
        k = gp.kernel_
        self._c = float(k.k1.k1.constant_value)
        self._ls = np.asarray(k.k1.k2.length_scale, float)
        noise = float(k.k2.noise_level)
        self._X = q / self._ls
        kxx = self._c * np.exp(-0.5 * _sqdist(self._X, self._X))
        kxx[np.diag_indices_from(kxx)] += noise
        from scipy.linalg import cho_factor, cho_solve

        self._alpha = cho_solve(cho_factor(kxx), (x - self._ym) / self._ys)

    def _fk_jac(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.atleast_2d(q) / self._ls
        ks = self._c * np.exp(-0.5 * _sqdist(z, self._X))  # (M, N)
        mean = ks @ self._alpha  # (M, 3)
        # d k / d q = -k * (z - X) / ls
        diff = z[:, None, :] - self._X[None, :, :]  # (M, N, n)
        grad = -np.einsum("mn,mnj,nd->mdj", ks, diff, self._alpha) / self._ls
        return self._ym + mean * self._ys, grad * self._ys[None, :, None]


def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.maximum((a**2).sum(1)[:, None] + (b**2).sum(1)[None, :] - 2 * a @ b.T, 0.0)


def _walk(rng: np.random.Generator, home: np.ndarray, lo: np.ndarray, hi: np.ndarray,
          duration: float, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A random walk on a 1 ms grid that fills the box evenly: ``q = home + HALF
    tri(theta)`` (``tri`` the triangle wave, so each joint sweeps the box at a steady
    speed and turns back at its faces), ``theta`` integrating an Ornstein-Uhlenbeck
    angular speed (1 s correlation; joint speeds about 0.8 rad/s rms times ``speed``),
    clipped into the limits."""
    dt, tc, w_rms = 1e-3, 1.0, 2.0 * speed
    m = int(duration / dt) + 2
    n = home.size
    w = np.empty((m, n))
    w[0] = rng.normal(0, w_rms, n)
    a, b = np.exp(-dt / tc), w_rms * np.sqrt(1 - np.exp(-2 * dt / tc))
    noise = rng.normal(0, 1, (m, n)) * b
    for i in range(1, m):
        w[i] = a * w[i - 1] + noise[i]
    theta = rng.uniform(0, 2 * np.pi, n) + np.cumsum(w, axis=0) * dt
    t = np.arange(m) * dt
    tri = (2 / np.pi) * np.arcsin(np.sin(theta))
    return t, np.clip(home + HALF * tri, lo, hi)


def _interp(t_grid: np.ndarray, q_grid: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, t_grid, q_grid[:, j]) for j in range(q_grid.shape[1])])


def make_babbling(robot: NonIdealRobot, case: str, n: int, noise: float, seed: int,
                  home: np.ndarray, arm: Any, *, seconds: float | None = None,
                  speed: float = 1.0, every: int = 1) -> tuple[list[str], np.ndarray]:  # fmt: skip
    """The CSV's columns and rows for one case (NaN rows included).

    Walks: ``seconds`` the recording's length (default from ``n``, see the cases),
    ``speed`` the walk's joint speeds relative to the default, ``every`` keeps every
    ``every``-th sample of the recording (the same motion at a lower rate)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(arm.lower, home - HALF), np.minimum(arm.upper, home + HALF)
    bad = case != "rand"
    if case.startswith("rand"):
        q = rng.uniform(lo, hi, (n, home.size))
        t, x = None, robot.fk(q)
    else:
        rate = 10.0 if case.startswith("walk10") and not case.startswith("walk100") else 100.0
        lag = 0.0 if case.endswith("/0") else 0.020
        # a 100 Hz recording of N samples lasts N / 100 s, too short to cover the box:
        # it records WALK100_FACTOR times as many (2.5x fewer seconds than the 10 Hz one)
        n_rec = int(n * (WALK100_FACTOR if rate == 100.0 else 1) * 1.01) + 2  # 1 % dropped
        if seconds is not None:
            n_rec = int(seconds * rate * 1.01) + 2
        t = np.arange(n_rec) / rate
        tg, qg = _walk(rng, home, lo, hi, t[-1] + 0.1, speed)
        t = t[:: max(int(every), 1)]
        t = t + 0.05  # the lagged position needs joints before t
        q = _interp(tg, qg, t)
        x = robot.fk(_interp(tg, qg, t - lag))
    x = x + rng.normal(0, noise, x.shape)
    if case == "rand+out":
        k = rng.permutation(n)[: n // 100]
        d = rng.normal(size=(k.size, 3))
        x[k] += d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.05, 0.2, (k.size, 1))
    cols = [*robot.spec.active_joints, "x", "y", "z"]
    rows = np.column_stack([q, x])
    if t is not None:
        cols, rows = ["t", *cols], np.column_stack([t, rows])
    if bad:
        m = rows.shape[0]
        keep = np.ones(m, bool)
        if t is not None:  # dropped rows (a gap in the recording)
            keep[rng.permutation(m)[: m // 100]] = False
        rows = rows[keep]
        m = rows.shape[0]
        nan = rng.permutation(m)[: m // 200]
        rows[nan, rng.integers(0, rows.shape[1], nan.size)] = np.nan
        dup = np.sort(rng.permutation(np.arange(1, m))[: m // 200])
        rows = np.insert(rows, dup, rows[dup - 1], axis=0)
    return cols, rows


def _err_mm(robot: NonIdealRobot, q: np.ndarray, target: np.ndarray) -> float:
    return 1000 * float(np.linalg.norm(robot.fk(q) - target, axis=1).mean())


def _record_tour(robot: NonIdealRobot, q_plan: np.ndarray, start: np.ndarray, noise: float,
                 seed: int, t0: float, *, rate: float = 100.0, lag: float = 0.020,
                 vel: float = 1.0, acc: float = 2.0) -> np.ndarray:  # fmt: skip
    """A planned round recorded as a real robot records it: the postures toured
    (``lpalfd plan-babbling --trajectory``'s order and timing at ``vel`` rad/s and ``acc``
    rad/s^2), sampled at ``rate`` from ``t0`` with the positions ``lag`` behind; rows
    ``t, q, x``."""
    from scipy.interpolate import CubicHermiteSpline

    from lpalfd.skills.tour import through_postures, tour

    order = tour(q_plan, start, vel)
    tk, qk, qdk = through_postures(np.vstack([start, q_plan[order], start]),
                                   velocity_limits=vel, acceleration_limits=acc)  # fmt: skip
    spline = CubicHermiteSpline(tk, qk, qdk, axis=0)
    t = np.arange(lag, tk[-1], 1.0 / rate)
    x = robot.fk(spline(t - lag)) + np.random.default_rng(seed + 7).normal(0, noise, (t.size, 3))
    return np.column_stack([t0 + t, spline(t), x])


def run(arm: str, case: str, n: int, *, noise: float, droop: float, seed: int,
        seconds: float | None = None, speed: float = 1.0, every: int = 1, gp: bool = True,
        plan: int = 0) -> dict[str, Any]:  # fmt: skip
    """One arm, one case: a row of the table (``seconds``, ``speed``, ``every``: the walk
    of :func:`make_babbling`; ``gp=False`` skips the GP peer; ``plan`` > 0: the row after
    a second round of ``plan`` postures planned from the first round's model, recorded
    as a tour, :func:`_record_tour`)."""
    spec = ARMS[arm]
    rb = Robot(arm)
    robot = NonIdealRobot(spec, droop_m=droop, seed=seed)
    human = load_arm("human")
    letter, teacher, h_home, r_home = letter_setup(arm, rb, seed)
    row: dict[str, Any] = {"arm": arm, "case": case, "n": n, "droop_mm": 1000 * robot.droop_m,
                           "calib_mm": 1000 * robot.calib_m}  # fmt: skip
    work = Path(tempfile.mkdtemp(prefix=f"ni_{arm}_"))
    try:
        cols, rows = make_babbling(robot, case, n, noise, seed, r_home, rb.arm,
                                   seconds=seconds, speed=speed, every=every)  # fmt: skip
        demo_csv = work / f"{letter}.csv"
        pts = teacher.points[letter][0]
        write_csv(demo_csv, ["t", "x", "y", "z"], np.column_stack([np.arange(len(pts)) * DT, pts]))
        toml = _toml(rb, rb.mapping, h_home)
        if plan:  # the URDF's joint limits: how far a planned round may go
            from bench_real_clips import _with_limits

            toml = _with_limits(toml, rb)
        (work / "robot.toml").write_text(toml)
        cfg = tw.load_config(work / "robot.toml")
        demos = tw.read_demos([demo_csv], human.joint_names)
        model, qb, xb = _fit(work, cols, rows, cfg, demos, row)
        if plan:
            from lpalfd.transfer.planning import plan_babbling

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                planned = plan_babbling(model, demos, plan, random_state=seed)
            ok = np.all(np.isfinite(rows), axis=1)
            t_end = float(rows[ok, 0].max()) + 10.0  # a gap: the second round's own segment
            extra = _record_tour(robot, planned.q, model.robot_home, noise, seed, t_end)
            row["plan_s"] = float(extra[-1, 0] - extra[0, 0])
            model, qb, xb = _fit(work, cols, np.vstack([rows, extra]), cfg, demos, row)
        for refine in (False, True):
            tag = "ref" if refine else "lpa"
            with warnings.catch_warnings(record=True) as cw:
                warnings.simplefilter("always")
                skill = make_skill(model, demos, progress=False, refine=refine)
            d = skill.demonstrations[0]
            target = d.target_path
            row[tag] = _err_mm(robot, d.joints, target)
            row[f"{tag}_est"] = 1000 * d.extra["estimated_error_m"]
            row[f"{tag}_warn"] = [str(w.message) for w in cw]
            if refine:
                _, qr = skill.rollout()
                row["roll"] = 1000 * float(
                    np.linalg.norm(robot.fk(qr) - _resample(target, qr.shape[0]), axis=1).mean()
                )
        fwd = model.forward_model()
        row["lik"] = _err_mm(robot, learned_ik_baseline(fwd, target, model.robot_home).q, target)
        row["gp"] = np.nan
        if gp:
            ok = np.all(np.isfinite(np.column_stack([qb, xb])), axis=1)
            gpa = GPArm(qb[ok], xb[ok], seed=seed)
            row["gp"] = _err_mm(robot, learned_ik_baseline(gpa, target, model.robot_home).q, target)
        urdf = rb.arm.ik_trajectory(target, model.robot_home, tol=1e-6)
        row["urdf"] = _err_mm(robot, urdf.q, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return row


def _fit(work: Path, cols: list[str], rows: np.ndarray, cfg: Any, demos: Any,
         row: dict[str, Any]) -> tuple[Any, np.ndarray, np.ndarray]:  # fmt: skip
    """``fit`` on the babbling written as its CSV (the CLI's reading and fitting code);
    the row gets the fit's time, lag, outliers, warnings."""
    bab = work / "babble.csv"
    write_csv(bab, cols, rows)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        qb, xb, table = tw.read_robot_babbling(bab, cfg.joints, drop_invalid=True)
    kw: dict[str, Any] = {"babble_info": {"dropped": len(table.dropped)}}
    if "times" in inspect.signature(tw.fit_model).parameters and hasattr(tw, "babbling_times"):
        kw["times"] = tw.babbling_times(table)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught_fit:
        warnings.simplefilter("always")
        model = tw.fit_model(qb, xb, cfg, demos, progress=False, **kw)
    row["t_fit_s"] = time.perf_counter() - t0
    rec = model.summary.get("recording", {})
    row["lag_ms"] = 1000 * rec["lag_s"] if "lag_s" in rec else np.nan
    row["outliers"] = model.summary.get("babbling_outliers", {}).get("n", 0)
    row["out_turns"] = model.summary.get("babbling_outliers", {}).get("at_sharp_turns")
    row["n_rows"] = int(qb.shape[0])
    row["fit_warn"] = [str(w.message) for w in caught + caught_fit]
    return model, qb, xb


def _warned(msgs: list[str]) -> str:
    """``W`` estimated miss above the threshold, ``r`` samples not reachable within the
    babbled joint ranges, ``o`` outside the babbled region / estimate unreliable."""
    flags = [
        ("W", ("estimated to miss",)),
        ("r", ("not reachable",)),
        ("o", ("unreliable", "outside the babbled")),
    ]
    out = "".join(f for f, keys in flags if any(k in m for m in msgs for k in keys))
    return out or "-"


def _est_ok(est: float, true: float) -> bool:
    return abs(est - true) <= max(0.3 * true, 0.3) and est >= 0.8 * true


def print_rows(rows: list[dict[str, Any]]) -> None:
    """The table of the module docstring."""
    head = (f"{'arm':6s} {'case':10s} {'out':>3s} | {'LPA':>7s} {'est':>7s}  | {'+ref':>7s} {'est':>7s}  "
            f"{'roll':>7s} | {'L-IK':>7s} {'GP':>7s} {'URDF':>7s} | {'lag':>5s} {'W-L':>3s} {'W-R':>3s} | "
            f"{'fit s':>5s}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for r in rows:
        w_l = _warned(r["lpa_warn"] + r["fit_warn"])
        w_r = _warned(r["ref_warn"] + r["fit_warn"])
        miss_l = r["lpa"] > THRESHOLD_MM and "W" not in w_l
        miss_r = r["ref"] > THRESHOLD_MM and "W" not in w_r
        ref_ok = r["ref"] <= 0.3 or not r["case"].startswith("rand")
        lag = f"{r['lag_ms']:5.1f}" if np.isfinite(r["lag_ms"]) else "    -"
        print(
            f"{r['arm']:6s} {r['case']:10s} {r['outliers']:3d} | {r['lpa']:7.2f} {r['lpa_est']:7.2f}"
            f"{' ' if _est_ok(r['lpa_est'], r['lpa']) else '!'}"
            f"{'!' if miss_l else ' '}| {r['ref']:7.3f}{' ' if ref_ok else '!'}"
            f"{r['ref_est']:7.3f}{' ' if _est_ok(r['ref_est'], r['ref']) else '!'}"
            f"{'!' if miss_r else ' '}{r['roll']:7.3f} | {r['lik']:7.3f} {r['gp']:7.3f} "
            f"{r['urdf']:7.2f} | {lag} {w_l:>3s} {w_r:>3s} | {r['t_fit_s']:5.1f}"
        )
    turns = [f"{r['arm']} {r['case']} {r['out_turns']} of {r['outliers']}" for r in rows
             if r["outliers"] and r.get("out_turns") is not None]  # fmt: skip
    if turns:
        print("outliers of recordings within a sample of the joints' sharpest turns: "
              + ", ".join(turns))  # fmt: skip
    print("robots: " + "; ".join(sorted({f"{r['arm']} droop {r['droop_mm']:.1f} mm, "
                                         f"calibration {r['calib_mm']:.1f} mm"
                                         for r in rows})))  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=["panda", "ur5", "xarm7"], choices=list(ARMS))
    p.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    p.add_argument("--n", type=int, default=5000, help="babbling samples")
    p.add_argument("--noise", type=float, default=0.001, help="position noise std (m)")
    p.add_argument("--droop", type=float, default=0.003, help="mean tip droop (m)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="N = 2000 (a few minutes)")
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="walks: the recording's length (s; default from N, see the cases)",
    )
    p.add_argument("--speed", type=float, default=1.0, help="walks: joint speed factor")
    p.add_argument("--every", type=int, default=1, help="walks: keep every k-th sample")
    p.add_argument(
        "--plan",
        type=int,
        default=0,
        metavar="M",
        help="a second round of M planned postures recorded as a tour",
    )
    p.add_argument("--no-gp", action="store_true", help="skip the GP peer")  # fmt: skip
    args = p.parse_args(argv)
    n = 2000 if args.quick else args.n
    rows = []
    walk = {"seconds": args.seconds, "speed": args.speed, "every": args.every,
            "plan": args.plan, "gp": not args.no_gp}  # fmt: skip
    for arm in args.arms:
        for case in args.cases:
            r = run(arm, case, n, noise=args.noise, droop=args.droop, seed=args.seed, **walk)
            rows.append(r)
            print(f"  [{arm} {case}: fit {r['t_fit_s']:.1f} s]", file=sys.stderr, flush=True)
    print(f"N = {n}, noise {args.noise * 1000:.1f} mm, seed {args.seed}; errors in mm through "
          "the non-ideal robot")  # fmt: skip
    print_rows(rows)


if __name__ == "__main__":
    main()
