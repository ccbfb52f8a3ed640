"""Paper-style figures for any plant. Each ``plot_*`` takes ``ax=`` (made if None) and
returns what it drew.

Run figures accept a :class:`~fpijax.RunResult` (or its ``traces`` dict); sweep maps a
:class:`~fpijax.SweepResult`. Names, components and units come from the plant declaration
and the config: this package never imports the simulation engine. Importing it registers
the figures of a run and a sweep with the result protocol (``fpijax._result.draw`` for
``plot``, ``figures`` for what ``save`` writes); matplotlib is imported only to draw.
"""

from fpijax.plots._common import close as close
from fpijax.plots._common import log_tick_values as log_tick_values
from fpijax.plots._common import log_ticks as log_ticks
from fpijax.plots._common import number as number
from fpijax.plots._common import preset_title as preset_title
from fpijax.plots._common import pretty_unit as pretty_unit
from fpijax.plots._compare import compare as compare
from fpijax.plots._compare import compare_figure as compare_figure
from fpijax.plots._compare import difference_labels as difference_labels
from fpijax.plots._run import RUN_FIGURES as RUN_FIGURES
from fpijax.plots._run import clipped_cycles as clipped_cycles
from fpijax.plots._run import divergence_time as divergence_time
from fpijax.plots._run import plant_of as plant_of
from fpijax.plots._run import plot_error as plot_error
from fpijax.plots._run import plot_force as plot_force
from fpijax.plots._run import plot_metrics as plot_metrics
from fpijax.plots._run import plot_paper as plot_paper
from fpijax.plots._run import plot_phase as plot_phase
from fpijax.plots._run import plot_phi as plot_phi
from fpijax.plots._run import plot_responses as plot_responses
from fpijax.plots._run import plot_states as plot_states
from fpijax.plots._run import plot_tracking as plot_tracking
from fpijax.plots._run import run_figures as run_figures
from fpijax.plots._sweep import LABELS as LABELS
from fpijax.plots._sweep import MAP_SUMMARIES as MAP_SUMMARIES
from fpijax.plots._sweep import RAW_MAP_SUMMARIES as RAW_MAP_SUMMARIES
from fpijax.plots._sweep import adds_information as adds_information
from fpijax.plots._sweep import axis_label as axis_label
from fpijax.plots._sweep import every_point_is_a_floor as every_point_is_a_floor
from fpijax.plots._sweep import map_summaries as map_summaries
from fpijax.plots._sweep import model_value as model_value
from fpijax.plots._sweep import plot_sweep as plot_sweep
from fpijax.plots._sweep import plot_sweep_1d as plot_sweep_1d
from fpijax.plots._sweep import plot_sweep_2d as plot_sweep_2d
from fpijax.plots._sweep import plot_sweep_curves as plot_sweep_curves
from fpijax.plots._sweep import reference_label as reference_label
from fpijax.plots._sweep import significance_name as significance_name
from fpijax.plots._sweep import summary_label as summary_label
from fpijax.plots._sweep import sweep_figures as sweep_figures

# isort: split
# The analyses' figures; importing each module registers its result class with draw.
from fpijax.plots._design import plot_design as plot_design
from fpijax.plots._design import plot_design_history as plot_design_history
from fpijax.plots._design import plot_design_nominal as plot_design_nominal
from fpijax.plots._gsa import plot_gsa as plot_gsa
from fpijax.plots._gsa import plot_indices as plot_indices
from fpijax.plots._identifiability import plot_collinearity as plot_collinearity
from fpijax.plots._identifiability import plot_identifiability as plot_identifiability
from fpijax.plots._identifiability import plot_sensitivity_traces as plot_sensitivity_traces
from fpijax.plots._identify import plot_estimates as plot_estimates
from fpijax.plots._identify import plot_identify as plot_identify
from fpijax.plots._identify import plot_loss as plot_loss
from fpijax.plots._rank import plot_rank as plot_rank
from fpijax.plots._sensitivity import plot_sensitivity as plot_sensitivity
from fpijax.plots._sensitivity import plot_tornado as plot_tornado
from fpijax.plots._sensitivity import tornado_figure as tornado_figure
