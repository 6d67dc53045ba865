"""The paper's experiments, one module per table or figure, registered by target name.

Each experiment takes the `Context` and returns a `Section` of REPRODUCTION.md with the
paper's numbers (`aapd_tools.reproduce.paper`) beside ours:

- `repertoires`: the training Ys; `d0_sweep`: Figs. 5 and 12; `single`: Table 2 /
  Fig. 6; `earliness`: Table 2 beside the earliness limit and the readings of its pairs
  (`readings`); `swarm_size`: Fig. 7; `multi`: Fig. 8; `diagnosis`: Fig. 9; `complete`:
  Fig. 10; `sudden`: Fig. 11; `foraging`: Table 3, Figs. 13-14; `comparison`: the F_β
  of §Comparisons; `compare` (module `detectors`): AAPD and its peers side by side;
  `calibration`: readings and simulator choices one at a time; `beyond` (modules
  `beyond*`): the paper's model, each labelled variant alone and the tuned profile side
  by side (issue 14; the rows: `aapd_tools.reproduce.variants`);
- `common`: tables, medians, notes, the foraging scenarios and the training Ys that
  several experiments share; `charts`: the figures they draw.

Grids and replicate counts (choices where the full paper grid is not affordable in
15 minutes on 2 cores, written in each section):

- full: R replicates (default 10) of 900 s on the paper's grids: Fig. 7 N = 2…10 and
  Fig. 8 K = 1…10 (closed loop), Fig. 10 N = 2…10 and Fig. 11 K = 1…10, all with R
  replicates; Fig. 12 d0 = 0.50, 0.55, …, 0.80 (0.3·R replicates per point; the paper
  gives no grid);
- quick: R (default 2), 450 s runs, two or three grid points per axis.

Shared results: the training repertoires and the Fig. 12 oracle grid are computed once
per run and reused (`Context.store`); all task results are cached.
"""

from aapd_tools.reproduce.experiments.beyond import exp_beyond
from aapd_tools.reproduce.experiments.calibration import exp_calibration
from aapd_tools.reproduce.experiments.common import Experiment
from aapd_tools.reproduce.experiments.comparison import exp_comparison
from aapd_tools.reproduce.experiments.complete import exp_complete
from aapd_tools.reproduce.experiments.d0_sweep import exp_d0_sweep
from aapd_tools.reproduce.experiments.detectors import exp_compare
from aapd_tools.reproduce.experiments.diagnosis import exp_diagnosis
from aapd_tools.reproduce.experiments.earliness import exp_earliness
from aapd_tools.reproduce.experiments.foraging import exp_foraging
from aapd_tools.reproduce.experiments.multi import exp_multi
from aapd_tools.reproduce.experiments.repertoires import exp_repertoires
from aapd_tools.reproduce.experiments.single import exp_single
from aapd_tools.reproduce.experiments.sudden import exp_sudden
from aapd_tools.reproduce.experiments.swarm_size import exp_swarm_size
from aapd_tools.vocab import ExperimentName

__all__ = ["EXPERIMENTS", "ORDER", "Experiment"]

#: Target name (an `aapd_tools.vocab.ExperimentName` but ``all``) -> experiment, in report order.
EXPERIMENTS: dict[str, Experiment] = {
    ExperimentName.repertoires: exp_repertoires,
    ExperimentName.d0_sweep: exp_d0_sweep,
    ExperimentName.single_degrading: exp_single,
    ExperimentName.earliness: exp_earliness,
    ExperimentName.swarm_size: exp_swarm_size,
    ExperimentName.multi_degrading: exp_multi,
    ExperimentName.diagnosis: exp_diagnosis,
    ExperimentName.complete_failure: exp_complete,
    ExperimentName.sudden: exp_sudden,
    ExperimentName.foraging: exp_foraging,
    ExperimentName.comparison: exp_comparison,
    ExperimentName.compare: exp_compare,
    ExperimentName.calibration: exp_calibration,
    ExperimentName.beyond: exp_beyond,
}

#: Report order (the plain words).
ORDER = tuple(str(name) for name in EXPERIMENTS)
