"""springmesh bench's timing machinery: solvers timed chunk by chunk in turn, ratios taken round by round,
and peers that run exactly the steps asked of them (a timing that counts wrong steps is wrong by that factor)."""

from __future__ import annotations

import numpy as np
import pytest

from springmesh.benchmarks import bench


def test_chunks_take_turns_and_rotate_who_goes_first():
    calls = []
    advances = {name: (lambda k, name=name: calls.append((name, k))) for name in ("a", "b", "c")}
    times = bench._chunks(advances, 30)
    assert {n: len(t) for n, t in times.items()} == {"a": bench.CHUNKS, "b": bench.CHUNKS, "c": bench.CHUNKS}
    assert bench.WARM_STEPS == 1
    warm, timed = calls[0::2], calls[1::2]
    assert [n for n, _ in warm] == [n for n, _ in timed]  # each chunk follows an untimed step of its own solver
    assert all(k == 1 for _, k in warm) and all(k == 3 for _, k in timed)
    calls = timed
    rounds = [[n for n, _ in calls[3 * r:3 * r + 3]] for r in range(bench.CHUNKS)]
    assert all(sorted(r) == ["a", "b", "c"] for r in rounds)  # every round runs each solver once
    assert [r[0] for r in rounds[:3]] == ["a", "b", "c"]  # and a different one starts it


def test_the_warm_step_before_a_chunk_is_not_timed():
    import time

    def advance(k):  # a warm step of 20 ms; the timed chunks of 5 steps cost nothing
        if k == bench.WARM_STEPS:
            time.sleep(0.02)

    times = bench._chunks({"a": advance, "b": advance}, 5 * bench.CHUNKS)
    assert max(max(t) for t in times.values()) < 0.002  # 20 ms over 5 steps would be 4 ms a step


def test_paired_ratio_is_the_median_of_the_rounds_ratios():
    """A slow spell that doubles both solvers' chunks in two rounds leaves the round-by-round ratio at 4;
    the ratio of the two medians would be thrown off by where the slow rounds fall."""
    fast = [1.0, 1.0, 2.0, 2.0, 1.0]
    peer = [4.0, 4.0, 8.0, 8.0, 4.0]
    row = lambda ts: {"step_s": float(np.median(ts)), "chunk_step_s": ";".join(map(str, ts))}  # noqa: E731
    assert bench.paired_ratio(row(fast), row(peer)) == pytest.approx(4.0)
    assert bench.paired_ratio({"step_s": 2.0}, {"step_s": 5.0}) == pytest.approx(2.5)  # rows without chunks


@pytest.mark.parametrize("variant", ["newton-semi", "newton-vbd"])
def test_newton_peer_runs_exactly_the_steps_asked(variant):
    """newton-vbd takes one solver step per dt, which swaps Newton's two states, so its graphs alternate;
    k steps in one call must end where k calls of one step do (a graph holding two steps would run 2k)."""
    pytest.importorskip("newton")
    from springmesh.benchmarks import newton_peer

    scene = bench.sheet("SJ", 4)
    ends = []
    for calls in ([5], [1, 1, 1, 1, 1]):
        prep = newton_peer.prepare(scene, variant, warmup=0)
        for k in calls:
            prep.advance(k)
        ends.append(prep.finish()["d_mean_m"])
    assert np.isfinite(ends[0]) and ends[0] == pytest.approx(ends[1], rel=1e-6, abs=1e-9)
    more = newton_peer.prepare(scene, variant, warmup=0)
    more.advance(10)
    assert more.finish()["d_mean_m"] != pytest.approx(ends[0], rel=1e-6, abs=1e-9)  # the count matters at all
