"""Two identical stepped runs (fresh simulator process each, same command profile) give
bit-identical telemetry: the same sequence of (ID, payload) on the bus, frame for frame."""

CYCLES = 300


def profile(k):
    # pitch and yaw both move, with a reversal, so the whole model is exercised
    if k < 10:
        return (0.0, 0.0)
    if k < 150:
        return (1.5, -1.0)
    return (-0.5, 0.75)


def test_two_stepped_runs_are_bit_identical(bench):
    runs = [bench(CYCLES, profile, name=f"run{i}") for i in (1, 2)]
    for r in runs:
        r.assert_common()
    a, b = ([(f.arbitration_id, f.is_extended, f.data) for f in r.emu.received] for r in runs)
    assert len(a) == len(b), f"frame counts differ: {len(a)} vs {len(b)}"
    diffs = [(i, x, y) for i, (x, y) in enumerate(zip(a, b)) if x != y]
    assert not diffs, (f"{len(diffs)} of {len(a)} frames differ; first: "
                       + "; ".join(f"#{i}: 0x{x[0]:03X} {x[2].hex()} vs 0x{y[0]:03X} {y[2].hex()}"
                                   for i, x, y in diffs[:5]))
    # the per-cycle model output the simulator logged is deterministic too
    sa, sb = ((r.outdir / "signals.csv").read_bytes() for r in runs)
    assert sa == sb, "signals.csv differs between the two runs"
