"""The figures at the end reuse the maps the loop made at the snapshot times (issue 19 item 3)."""

import numpy as np

from nbtrack import scenario, sim
from nbtrack.sim.results import reconstruction_at


def test_snapshot_maps_are_the_maps_remade_at_the_end():
    scn = scenario.paper_scenario()
    scn = scn.replace(duration=900.0, output={**scn.output.model_dump(), "snapshot_hours": (0.125, 0.2),
                                               "metrics_interval": 450.0, "progress": False})
    result = sim.run(scn)
    assert sorted(result.snapshot_maps) == [450.0]  # 0.2 h = 720 s is not a metrics time: remade at the end
    kept = result.snapshot_maps[450.0]
    remade = reconstruction_at(result.record, result.field, 450.0, scn)
    assert np.array_equal(kept, remade)
    assert not np.array_equal(kept, result.reconstruction_log10)  # a map of its own time, not the end's
