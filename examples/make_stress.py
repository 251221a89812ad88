"""Writes examples/stress_*.toml (issue 17)."""
import numpy as np, tomli_w
from nbtrack import scenario

def lattice(n, x0, y0, spacing=30.0, cols=None):
    cols = cols or int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    return np.column_stack([x0 + spacing * (k % cols), y0 + spacing * (k // cols)])

def write(name, header, vehicles, drops=0.0):
    base = scenario.paper_scenario()
    data = {"name": name, "seed": 1, "duration": 1800.0, "plume": "default",
            "vehicles": [{"start": [float(x), float(y)], "level": lv} for (x, y), lv in vehicles],
            "sampling": {"strategy": "track-nospread"},
            "control": {"plans": "auto"}}
    if drops:
        data["faults"] = {"message_drop": drops}
    text = "".join(f"# {line}\n" for line in header) + tomli_w.dumps(data)
    scenario.from_toml(text)  # valid
    open(f"examples/{name}.toml", "w").write(text)

common = ["Stress scenario of issue 17 (docs/control.md, 'Safety by construction'): the sampler without the",
          "same-level repulsion (track-nospread), vehicles started on a 30 m lattice;",
          "above control.n_max the vehicles fly with communicated plans (control.plans = \"auto\").",
          "python benchmarks/bench_stress.py runs it over seeds and reports the closest pair between steps."]
for n in (24, 48):
    for drops in (0.0, 0.3):
        name = f"stress_lattice{n}" + ("_drop30" if drops else "")
        write(name, [f"{n} vehicles, all on one level (1e-6)."] + common + (["With 30 % of the messages (samples and plans) dropped per link and step."] if drops else []),
              [(p, 1e-6) for p in lattice(n, 500.0, 500.0)], drops)
# two groups flying through each other along the plume axis: group A (12) starts downwind on the axis
# and tracks the inner level 1e-5 (upwind, near the source); group B (12) starts near the source and
# tracks the outer level 1e-7 (downwind)
A = [(p, 1e-5) for p in lattice(12, 2600.0, 1780.0, cols=4)]
B = [(p, 1e-7) for p in lattice(12, 1250.0, 1100.0, cols=4)]
for drops in (0.0, 0.3):
    name = "stress_crossing" + ("_drop30" if drops else "")
    write(name, ["Two groups of 12 whose levels lie on the other group's side: group A starts downwind on the plume",
                 "axis and tracks 1e-5 (near the source), group B starts near the source and tracks 1e-7."]
          + common + (["With 30 % of the messages (samples and plans) dropped per link and step."] if drops else []),
          A + B, drops)
