"""The throughput benchmark's report (:mod:`baselines.throughput`): the table of rates and the
target checks (``parallel_env`` against MPE, the vector envs against VMAS and the fused
reference, memory, the per-agent cost over fleet sizes, the Numba threads' speed-up).
"""

from __future__ import annotations

from baselines.throughput_cases import OPTION_CONFIGS, PER_AGENT_FLEETS
from baselines.throughput_measure import Row

MEMORY_TARGET_MIB = 1024.0
#: the throughput targets: (a) parallel_env / MPE, (b) vector env / VMAS, fused / vector env,
#: (d) per-agent cost at the largest / the smallest fleet
TARGET_MPE, TARGET_VMAS, TARGET_FUSED, TARGET_PER_AGENT = 6.0, 1.0, 1.5, 1.5
#: (f) the slowdown of each option row (a modem, a leader failure, bursts) against the default
TARGET_OPTION = 1.2
#: rows timed while other processes kept more cores busy than this are marked in the table
NOISY_CORES = 0.15


def fmt_rate(x: float | None) -> str:
    if x is None:
        return "-"
    if x >= 1e6:
        return f"{x / 1e6:,.2f} M"
    if x >= 1e4:
        return f"{x / 1e3:,.1f} k"
    return f"{x:,.1f}"


def format_table(rows: list[Row]) -> str:
    head = (
        f"{'row':<40} {'N':>5} {'veh':>6} {'calls/s':>10} {'env-steps/s':>12} "
        f"{'veh-steps/s':>12} {'spread':>6} {'others':>6}  note"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        veh = "-" if r.vehicles is None else str(r.vehicles)
        lead = f"{r.name:<40} {r.num_envs:>5} {veh:>6}"
        if r.group == "memory":
            val = f"peak {r.extra['peak_mib']:.0f} MiB ({r.note})" if r.status == "ok" else r.status
            lines.append(f"{lead}  {val}")
            continue
        if r.status != "ok":
            lines.append(f"{lead}  {r.status}")
            continue
        spread = "-"
        if len(r.repeats) > 1 and r.calls_per_s:
            spread = f"{50 * (max(r.repeats) - min(r.repeats)) / r.calls_per_s:.0f}%"
        noise = "-" if r.others_cpu is None else f"{r.others_cpu:.2f}"
        if r.others_cpu is not None and r.others_cpu > NOISY_CORES:
            noise += "!"
        lines.append(
            f"{lead} {fmt_rate(r.calls_per_s):>10} {fmt_rate(r.env_steps_per_s):>12} "
            f"{fmt_rate(r.vehicle_steps_per_s):>12} {spread:>6} {noise:>6}  {r.note}"
        )
    lines.append(
        "spread: half the range of the repeats / median; others: cores that other processes "
        f"kept busy during the timing ('!' above {NOISY_CORES}: a disturbed number)"
    )
    return "\n".join(lines)


def _find(rows: list[Row], group: str, num_envs: int | None = None, name_has: str = ""):
    for r in rows:
        if r.group == group and r.status == "ok" and name_has in r.name:
            if num_envs is None or r.num_envs == num_envs:
                return r
    return None


def _check(
    label: str, value: float | None, target: float, higher: bool, why: str = "", used=()
) -> dict:
    if value is None:
        return {"label": label, "ratio": None, "target": target, "result": f"n/a ({why})"}
    ok = value >= target if higher else value <= target
    out = {"label": label, "ratio": value, "target": target, "result": "PASS" if ok else "MISS"}
    noisy = [r for r in used if r is not None and (r.others_cpu or 0.0) > NOISY_CORES]
    if noisy:
        worst = max(r.others_cpu for r in noisy)
        out["note"] = (
            f"timed while other processes kept up to {worst:.2f} cores busy: repeat when quiet"
        )
    return out


def target_checks(rows: list[Row], total: int, formation_n: int, vmas_n: int) -> list[dict]:
    checks = []
    par, mpe = _find(rows, "parallel"), _find(rows, "mpe")
    ratio = par.calls_per_s / mpe.calls_per_s if par and mpe else None
    checks.append(
        _check(
            "(a) formation_v0.parallel_env().step (3 AUVs) / MPE simple_spread N=3 (cont.) steps/s",
            ratio,
            TARGET_MPE,
            True,
            "needs rows parallel and mpe",
            (par, mpe),
        )
    )
    vmas = _find(rows, "vmas", vmas_n)
    for group, n, label, fused_kind in (
        ("gym_vector", total, "single-AUV make_vec", "single-AUV"),
        ("formation_vector", formation_n, "FormationVectorEnv", "formation"),
    ):
        row = _find(rows, group, n)
        fused = _find(rows, "fused", name_has=fused_kind)
        veh = row.vehicles if row else "?"
        va = vmas.vehicles if vmas else "?"
        r = row.vehicle_steps_per_s / vmas.vehicle_steps_per_s if row and vmas else None
        checks.append(
            _check(
                f"(b) {label} N={n} ({veh} veh) / VMAS simple_spread {va} agents, agent-steps/s",
                r,
                TARGET_VMAS,
                True,
                f"needs rows {group} N={n} and vmas N={vmas_n}",
                (row, vmas),
            )
        )
        r = fused.vehicle_steps_per_s / row.vehicle_steps_per_s if row and fused else None
        checks.append(
            _check(
                f"(b) fused reference ({fused_kind}, {fused.vehicles if fused else '?'} veh) / "
                f"{label} N={n}: slowdown",
                r,
                TARGET_FUSED,
                False,
                f"needs rows fused and {group} N={n}",
                (row, fused),
            )
        )
    fleets = [_find(rows, "per_agent", name_has=f" {v} AUVs") for v in PER_AGENT_FLEETS]
    ok = [r for r in fleets if r is not None and r.vehicle_steps_per_s]
    cost = None
    if len(ok) == len(PER_AGENT_FLEETS):
        cost = (1.0 / ok[-1].vehicle_steps_per_s) / (1.0 / ok[0].vehicle_steps_per_s)
    checks.append(
        _check(
            f"(d) FormationVectorEnv cost per agent-step, {PER_AGENT_FLEETS[-1]} / "
            f"{PER_AGENT_FLEETS[0]} AUVs per formation",
            cost,
            TARGET_PER_AGENT,
            False,
            "needs the per_agent rows",
            fleets,
        )
    )
    if ok:
        checks[-1]["per_agent_ns"] = {r.name.split()[1]: 1e9 / r.vehicle_steps_per_s for r in ok}
    mem = _find(rows, "memory", name_has="FormationVectorEnv")
    checks.append(
        _check(
            f"(c) FormationVectorEnv N={mem.num_envs if mem else '?'} peak RSS / 1 GiB",
            mem.extra["peak_mib"] / MEMORY_TARGET_MIB if mem else None,
            1.0,
            False,
            "needs row memory (FormationVectorEnv)",
        )
    )
    if mem:
        checks[-1]["peak_mib"] = mem.extra["peak_mib"]
    checks.extend(_option_checks(rows))
    for label in ("make_vec PipelineFollowing-v0", "FormationVectorEnv"):
        one = _find(rows, "cores", name_has=f"{label}, 1 thread")
        many = [r for r in rows if r.group == "cores" and r.status == "ok"
                and r.name.startswith(f"{label}, ") and r is not one]  # fmt: skip
        if one is not None and many:
            speedup = many[0].calls_per_s / one.calls_per_s
            label_e = f"(e) {label}: {many[0].name.split(', ')[1]} / 1 thread, speed-up"
            c = _check(label_e, speedup, 1.0, True, "", (one, many[0]))
            c["result"] = "INFO"
            checks.append(c)
    if total != 8192:
        for c in checks[1:]:
            if "(c)" in c["label"] or "(f)" in c["label"]:
                continue
            c["size_note"] = f"measured at {total} vehicles, the target is stated at 8192"
    return checks


def _option_checks(rows: list[Row]) -> list[dict]:
    """(f) each option's slowdown against the default on the same env (fused rows; the
    ``unfused`` rows are for comparison only)."""
    checks = []
    for label in ("vector_env", "parallel_env"):
        base = next((r for r in rows if r.group == "options" and r.status == "ok"
                     and r.name == f"{label}, default"), None)  # fmt: skip
        for option in list(OPTION_CONFIGS)[1:]:
            row = next((r for r in rows if r.group == "options" and r.status == "ok"
                        and r.name == f"{label}, {option}"), None)  # fmt: skip
            if base is None and row is None:
                continue
            ratio = base.calls_per_s / row.calls_per_s if base and row else None
            checks.append(
                _check(
                    f"(f) {label} {option} / default: slowdown",
                    ratio,
                    TARGET_OPTION,
                    False,
                    f"needs rows options {label}, default and {option}",
                    (base, row),
                )  # fmt: skip
            )
    return checks


def format_checks(checks: list[dict]) -> str:
    lines = []
    for c in checks:
        ratio = "-" if c["ratio"] is None else f"{c['ratio']:.2f}x"
        extra = f" ({c['peak_mib']:.0f} MiB)" if "peak_mib" in c else ""
        if "per_agent_ns" in c:
            extra = " (" + ", ".join(f"{k} AUVs {v:,.0f} ns" for k, v in c["per_agent_ns"].items())
            extra += ")"
        sign = ">=" if "(a)" in c["label"] or "VMAS" in c["label"] or "(e)" in c["label"] else "<="
        lines.append(
            f"{c['result']:<5} {c['label']}: {ratio}{extra} (target {sign} {c['target']:g})"
        )
        for key in ("size_note", "note"):
            if key in c:
                lines.append(f"      note: {c[key]}")
    return "\n".join(lines)
