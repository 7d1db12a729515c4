"""
A benchmark over many traverse pairs: the paper's Table II and Fig. 4 on Dask
=============================================================================

The paper's headline is a table over nine query/reference pairs (Table II) and bar plots of
what its model gains over fixed lengths on each (Fig. 4). :func:`~skvprseq.paper_benchmark`
runs the protocol on a list of pairs, one task per pair on a Dask cluster, and makes both,
with the metrics VPR benchmarks report beside them (Recall@N, AUC-PR, recall at 100 %
precision).

The pairs here:

- the real **Nordland** half (winter queries, summer references), cut into two stretches of
  894 frames, each its own pair;
- the real **corridor** pair (111 frames, with windows of 25 frames);
- three synthetic **worlds** of increasing difficulty
  (:func:`~skvprseq.datasets.make_traverse_pair`).

The same benchmark runs from a terminal with ``skvprseq benchmark benchmark.toml``: the TOML
file below is what this example reads.
"""
# sphinx_gallery_parallel = False

# %%
# The pairs, as a TOML file
# -------------------------
# The data live in the project's shared folder, next to the repository; sphinx-gallery runs
# this script from ``examples/``, by hand it may run from the repository root. Pairs whose
# data are absent are left out. Quick protocol settings keep the example short: no tuning,
# no ablation, straight sequences without contrast enhancement.
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
from distributed import Client, LocalCluster

from skvprseq.evaluation import load_benchmark_config, paper_benchmark
from skvprseq.plotting import BenchmarkDeltaDisplay

data = next(
    (
        root / ".." / "shared" / "data"
        for root in (Path.cwd().parent, Path.cwd())
        if (root / ".." / "shared" / "data").is_dir()
    ),
    Path("missing"),
).resolve()

config = """
[defaults]
tune = false
ablation = false
velocities = [1.0]
enhance = "none"
"""
nordland = data / "nordland"
if (nordland / "winter").is_dir():
    for start, stop in ((0, 894), (894, 1788)):
        config += f"""
[[pairs]]
name = "Nordland {start}-{stop}"
query = "{nordland / "winter"}"
reference = "{nordland / "summer"}"
tolerance = 2
query_frames = [{start}, {stop}]
reference_frames = [{start}, {stop}]
target_recall = 0.7
"""
corridor = data / "corridor"
if (corridor / "query").is_dir():
    config += f"""
[[pairs]]
name = "Corridor"
query = "{corridor / "query"}"
reference = "{corridor / "ref"}"
ground_truth = "{corridor / "ground_truth_pairs.npy"}"
target_recall = 0.6
chunk_size = 25
step = 2
"""
for difficulty, target in (("easy", 0.9), ("medium", 0.85), ("hard", 0.8)):
    config += f"""
[[pairs]]
name = "World ({difficulty})"
synthetic = {{ n_frames = 1200, n_features = 128, difficulty = "{difficulty}", random_state = 0 }}
target_recall = {target}
"""
folder = Path(tempfile.mkdtemp())
(folder / "benchmark.toml").write_text(config)
pairs = load_benchmark_config(folder / "benchmark.toml")
print([pair.name for pair in pairs])

# %%
# Run on a local Dask cluster
# ---------------------------
# One worker process per core, one thread each: a worker holds one pair at a time, and each
# pair's matrix products use one BLAS thread. ``out`` keeps every finished pair in
# ``out/pairs/<name>/``: calling again with the same folder runs only the pairs that did not
# finish. (Run as a script, put the cluster under ``if __name__ == "__main__":``: Dask's
# worker processes import the main script.)
with (
    LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster,
    Client(cluster) as client,
):
    result = paper_benchmark(pairs, client=client, out=folder / "out", progress=False)
print(result)

# %%
# Fig. 4: what Ours gains over fixed lengths
# ------------------------------------------
# Top: Ours' Sects % minus that of the fixed length of its median length. Bottom: the length
# the shortest fixed length needs to match Ours' Sects %, minus Ours' median length ("none"
# where no fixed length matches it).
fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 7), layout="constrained")
BenchmarkDeltaDisplay.from_benchmark(result, kind="sects", ax=top)
BenchmarkDeltaDisplay.from_benchmark(result, kind="length", ax=bottom)

# %%
# Each pair's own report is kept too, with the VPR metrics at every length:
print(result.pairs[0].text)
