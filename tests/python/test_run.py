"""Stepping and running: series on the scene's grid, callbacks, progress, Ctrl-C, the GIL,
determinism and copies."""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

import numpy as np
import pytest

import sandstir

from conftest import Interrupts, small_scene


def state(sim: sandstir.Simulation) -> tuple[np.ndarray, ...]:
    arrays = [sim.x, sim.y, sim.ids]
    if sim.vx is not None and sim.vy is not None:
        arrays += [sim.vx, sim.vy]
    return tuple(a.copy() for a in arrays)


def assert_same(a: sandstir.Simulation, b: sandstir.Simulation) -> None:
    for u, v in zip(state(a), state(b), strict=True):
        np.testing.assert_array_equal(u, v)
    assert a.t == b.t and a.collisions == b.collisions
    for key, col in a.series.items():
        np.testing.assert_array_equal(col, b.series[key], err_msg=key)


def test_step_and_run_reach_their_times(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    sim.step()
    assert sim.steps == 1 and sim.t == pytest.approx(sim.dt)
    sim.step(9)
    assert sim.steps == 10
    sim.step(0)
    assert sim.steps == 10
    sim.run(0.5)
    assert sim.t == pytest.approx(0.5)
    sim.run(0.25)  # already past: nothing to do
    assert sim.t == pytest.approx(0.5)
    sim.run()
    assert sim.t == pytest.approx(sim.t_end) and sim.steps == sim.plan["steps"]
    with pytest.raises(sandstir.ParameterError, match="t_end"):
        sim.run(float("nan"))
    with pytest.raises(sandstir.ParameterError, match="every"):
        sim.run(2.0, every=-1.0)
    with pytest.raises(TypeError, match="callable"):
        sim.run(2.0, callback=3)  # type: ignore[arg-type]


def test_series_follows_the_record_grid(scene: dict[str, Any]) -> None:
    # One run in one call, and the same run in many small steps, record the same series: the
    # series grid does not depend on how the run is cut up (apart from run's final record).
    whole = sandstir.Simulation(scene)
    whole.run()
    pieces = sandstir.Simulation(scene)
    for _ in range(pieces.plan["steps"] // 7):
        pieces.step(7)
    pieces.run()
    assert_same(whole, pieces)
    s = whole.series
    assert set(s) == {"t", "energy", "temperature", "dispersion", "collisions", "dissipated"}
    assert s["t"][0] == 0.0 and s["t"][-1] == pytest.approx(whole.t_end)
    np.testing.assert_allclose(np.diff(s["t"]), whole.plan["record_every"], rtol=1e-9)
    assert s["collisions"].dtype == np.uint64 and np.all(np.diff(s["collisions"].astype(np.int64)) >= 0)
    assert s["energy"][-1] == pytest.approx(whole.energy)


def test_callback_every_and_stop(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    times: list[float] = []
    sim.run(callback=lambda s: times.append(s.t), every=0.25)
    # every is rounded to whole steps; the run's last step is always reported.
    k = round(0.25 / sim.dt)
    np.testing.assert_allclose(times, [k * sim.dt, 2 * k * sim.dt, 3 * k * sim.dt, 1.0], rtol=1e-12)

    sim = sandstir.Simulation(scene)
    seen: list[float] = []

    def stop_at_half(s: sandstir.Simulation) -> bool:
        seen.append(s.t)
        return s.t < 0.5 - 1e-9

    sim.run(callback=stop_at_half, every=0.125)
    k = round(0.125 / sim.dt)
    assert len(seen) == 4
    assert sim.t == seen[-1] == pytest.approx(4 * k * sim.dt, rel=1e-12)

    # Default cadence: every record of the series.
    sim = sandstir.Simulation(scene)
    count = [0]
    sim.run(callback=lambda s: count.__setitem__(0, count[0] + 1))
    assert count[0] == len(sim.series["t"]) - 1


def test_callback_errors_propagate_with_a_consistent_state(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)

    raised_at: list[float] = []

    def boom(s: sandstir.Simulation) -> None:
        if s.t > 0.3:
            raised_at.append(s.t)
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        sim.run(callback=boom, every=0.1)
    assert len(raised_at) == 1 and sim.t == raised_at[0]
    sim.run()
    assert sim.t == pytest.approx(1.0)


def test_progress_with_tqdm(scene: dict[str, Any], capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("tqdm")
    sim = sandstir.Simulation(scene)
    sim.run(progress=True)
    err = capsys.readouterr().err
    assert f"{sim.plan['steps']}/{sim.plan['steps']}" in err


def test_progress_without_tqdm(
    scene: dict[str, Any], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)  # makes `import tqdm.auto` fail
    sim = sandstir.Simulation(scene)
    sim.run(progress=True)
    err = capsys.readouterr().err
    assert f"{sim.plan['steps']}/{sim.plan['steps']} steps (100 %)" in err


def slow_scene() -> dict[str, Any]:
    """A run of many seconds, to be interrupted."""
    return small_scene(particles={"count": 20000}, run={"t_end": 1000.0, "seed": 1})


def test_keyboard_interrupt_stops_at_a_step_boundary() -> None:
    sim = sandstir.Simulation(slow_scene())
    with Interrupts(lambda ending: ending.wait(0.3)) as stop:
        sim.run()
    assert stop.caught, "the run was not interrupted"
    assert 0 < sim.steps < sim.plan["steps"]
    assert sim.t == pytest.approx(sim.steps * sim.dt)
    assert np.all((sim.x >= 0) & (sim.x < 1)) and np.all(np.isfinite(sim.vx))
    steps = sim.steps
    sim.step(2)  # the simulation goes on from where it stopped
    assert sim.steps == steps + 2


def test_run_releases_the_gil() -> None:
    # The run (t_end = 1000, many minutes of work) ends only when another thread interrupts it,
    # and that thread first counts to 100 000 in Python, which it can do only while it holds the
    # GIL. A run that held the GIL would leave the counter stuck: the run would go on to its end
    # and the assertions below would fail (the run's length only guards against a hang). No
    # verdict depends on how fast the machine is.
    sim = sandstir.Simulation(slow_scene())
    ticks = [0]

    def count(ending: threading.Event) -> None:
        while ticks[0] < 100_000:
            ticks[0] += 1

    with Interrupts(count) as stop:
        sim.run()
    assert stop.caught and ticks[0] == 100_000
    assert 0 < sim.steps < sim.plan["steps"], "the run was not stopped by the counting thread"


def test_two_threads_cannot_use_one_simulation_at_once() -> None:
    # A second thread reads sim.x until the read is refused (the run holds the simulation), then
    # interrupts the run, which would otherwise last many minutes: the overlap of the read and the
    # run holds by construction, whatever the machine's speed.
    sim = sandstir.Simulation(slow_scene())
    errors: list[BaseException] = []

    def read_until_refused(ending: threading.Event) -> None:
        while not errors and not ending.is_set():
            try:
                _ = sim.x
            except RuntimeError as e:
                errors.append(e)
                return
            time.sleep(0.001)

    with Interrupts(read_until_refused) as stop:
        sim.run()
    assert stop.caught
    assert errors and "borrow" in str(errors[0]).lower()
    assert 0 < sim.steps < sim.plan["steps"]


def test_same_seed_same_arrays(scene: dict[str, Any]) -> None:
    a = sandstir.Simulation(scene)
    b = sandstir.Simulation(scene)
    a.run()
    b.run()
    assert_same(a, b)
    c = sandstir.Simulation(scene, run__seed=4)
    c.run()
    assert not np.array_equal(a.x, c.x)


def test_holding_views_does_not_change_the_run(scene: dict[str, Any]) -> None:
    # With views alive, each step continues on a clone of the engine; the result is identical.
    plain = sandstir.Simulation(scene)
    plain.run()
    held = sandstir.Simulation(scene)
    kept = []
    while held.steps < held.plan["steps"]:
        kept.append(held.x)
        held.run(callback=lambda s: False)  # one record interval at a time
    assert len(kept) > 10
    assert_same(plain, held)


def test_copy_is_independent_and_continues_identically(scene: dict[str, Any]) -> None:
    import copy

    sim = sandstir.Simulation(scene)
    sim.run(0.5)
    twin = sim.copy()
    also = copy.deepcopy(sim)
    assert_same(sim, twin)
    twin.run()
    assert sim.t == pytest.approx(0.5)
    sim.run()
    also.run()
    assert_same(sim, twin)
    assert_same(sim, also)
