"""Every figure nbtrack draws, in one place above the core (matplotlib, Agg backend).

- :mod:`~nbtrack.plots.mission` -- the paper's Fig. 3 (a)-(d), the metrics over time, the animation;
- :mod:`~nbtrack.plots.field` -- a concentration field (the paper's Fig. 1);
- :mod:`~nbtrack.plots.tracks` -- the sampler harness's tracks (``nbtrack ablate``);
- :mod:`~nbtrack.plots.campaign` -- a campaign's box plots and F1 over time (``nbtrack report``).

Functions take plain arrays (positions in m, fields in log10 kg/m^3) and write a file.
"""

from .campaign import campaign_boxes, campaign_f1_time
from .field import plot_field
from .mission import animate, centres_km, colour_of, comparison, draw_field, draw_true_contours, f1_over_time, snapshot, timeseries
from .tracks import tracks

__all__ = ["campaign_boxes", "campaign_f1_time", "animate", "centres_km", "colour_of", "comparison", "draw_field", "draw_true_contours", "f1_over_time", "plot_field", "snapshot",
           "timeseries", "tracks"]
