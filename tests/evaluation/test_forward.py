"""Forward validation of the coverage promise inside the calibration part (rolling origin)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from skvprseq import ground_truth_from_tolerance, make_chunks, protocol_from_sweep, sequence_sweep
from skvprseq.evaluation._forward import forward_check
from skvprseq.model._coverage import coverage_bound, worst_stretch


def plain_forward(met, cost, coverage, block_size, level, n_stretches=4, tolerance=5.0):
    """Calibrate on stretches 1..k by the bound, score stretch k + 1, for each k."""
    n_chunks = len(met[0])
    n_stretches = min(n_stretches, n_chunks // (2 * block_size))
    if n_stretches < 2:
        return None
    edges = [round(n_chunks * k / n_stretches) for k in range(n_stretches + 1)]
    steps = []
    for k in range(1, n_stretches):
        seen, stop = edges[k], edges[k + 1]
        rows = np.array([row[:seen] for row in met])
        bound = coverage_bound(rows, block_size=block_size, confidence_level=level)
        # One stretch is no worst-stretch check: the bound alone.
        if level is not None and seen >= 2 * 2 * block_size:
            bound = np.minimum(bound, worst_stretch(rows, block_size))
        costs = [float(np.mean(row[:seen])) for row in cost]
        sects = [float(np.mean(row)) for row in rows]
        reaching = [i for i in range(len(met)) if bound[i] >= 100 * coverage - 1e-9]
        if reaching:
            best = min(reaching, key=lambda i: (costs[i], -bound[i], i))
        else:
            best = min(range(len(met)), key=lambda i: (-bound[i], -sects[i], costs[i], i))
        checked = 100.0 * sum(met[best][seen:stop]) / (stop - seen)
        steps.append((seen, stop - seen, best, checked, checked >= 100 * coverage - tolerance))
    return steps


@settings(max_examples=30, deadline=None)
@given(
    met=arrays(bool, st.tuples(st.integers(1, 4), st.integers(1, 50))),
    coverage=st.floats(0.3, 1.0),
    block_size=st.integers(1, 5),
    level=st.sampled_from([None, 0.8, 0.9]),
)
def test_the_forward_steps_follow_the_definition(met, coverage, block_size, level):
    cost = np.arange(1.0, len(met) + 1)[:, None] * np.ones(met.shape)
    record = {"met": met, "chunk_length": cost, "block_size": block_size, "confidence_level": level}
    forward = forward_check(record, coverage)
    expected = plain_forward(met.tolist(), cost.tolist(), coverage, block_size, level)
    if expected is None:
        assert forward is None
        return
    got = [
        (s["calibrated_on"], s["checked_on"], s["setting"], s["sects"], s["kept"])
        for s in forward["steps"]
    ]
    assert [g[:3] for g in got] == [e[:3] for e in expected]
    np.testing.assert_allclose([g[3] for g in got], [e[3] for e in expected])
    assert [g[4] for g in got] == [e[4] for e in expected]
    assert forward["kept"] == sum(e[4] for e in expected) and forward["n_steps"] == len(expected)


@pytest.fixture(scope="module")
def harder_later(route):
    """A random walk whose query is clean for 330 frames and noisy after: the calibration
    part (chunks 0 to 125, frames 0 to 665) is clean in its first half and noisy in its
    second."""
    _, reference = route(1300, 0)
    noise = np.where(np.arange(1300) < 330, 0.2, 1.5)[:, None]
    rng = np.random.default_rng(1)
    query = (reference + rng.normal(size=reference.shape) * noise).astype(np.float32)
    chunks = make_chunks(1300, size=40, step=5)
    truth = ground_truth_from_tolerance(1300, tolerance=2)
    sweep = sequence_sweep(query, reference, truth, chunks, per_query=True, progress=False)
    return sweep, chunks.reference_windows(reference)


def test_a_harder_next_stretch_breaks_the_promise_and_the_report_says_so(
    harder_later, ridge_pipeline
):
    sweep, windows = harder_later
    report = protocol_from_sweep(
        sweep,
        windows,
        target_recall=0.8,
        estimator=ridge_pipeline(),
        param_grid=None,
        ablation=False,
        coverage=0.8,
    )
    found = report.coverage["methods"]["Fixed (calibrated)"]
    steps = found["forward"]["steps"]
    # Calibrated on the clean first stretch, length 1 is enough there and the next stretch
    # is still clean; calibrated on the first two, the next one is noisy and length 1 fails.
    assert [step["calibrated_on"] for step in steps] == [32, 63, 94]
    assert (steps[0]["setting"], steps[0]["kept"]) == (0, True)
    assert (steps[1]["setting"], steps[1]["kept"]) == (0, False)
    assert steps[1]["sects"] < 75
    # On the whole calibration part, no length meets the target on 80 % of every stretch.
    assert found["worst_stretch"] < 80 and not found["supported"] and not found["promised"]
    text = str(report)
    assert "Fixed (calibrated): not promised; bound" in text
    assert f"kept on {found['forward']['kept']} of 3 forward steps" in text
    assert "Fixed (calibrated): coverage 0.8 cannot be promised at confidence 0.9" in text
