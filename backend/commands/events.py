"""`mrec events`: what happened to the box on its trip (legs, stops, shocks, drops, tilts), judged
by an event profile; from a flash dump or from a CSV of samples from any logger.

The dump is parsed and each segment fused by the fusion entry points (as `mrec fuse` does); the
detection is transport.detect, the judgement transport.profiles. No store is involved.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import typer

from backend import exits
from backend.cli_options import DataDir
from backend.command_inputs import read_calibration, read_dump
from backend.times import ms_to_iso

if TYPE_CHECKING:
    from transport import DetectionConfig, Profile, TripReport
    from transport.profiles import Evaluation

# fusion and transport (numba, scipy) are imported where a command needs them: every `mrec`
# command imports this module, and `mrec board` or `mrec users` should not wait for them


def _profile(value: str) -> Profile:
    from transport import Profile, ProfileError, get_profile

    if value.endswith(".json"):
        path = Path(value)
        if not path.exists():
            raise exits.fail(f"{path}: no such profile file", exits.EXIT_NOT_FOUND)
        try:
            return Profile.from_dict(json.loads(path.read_text()))
        except (OSError, ValueError) as e:
            raise exits.fail(f"{path}: not a profile: {e}", exits.EXIT_BAD_INPUT)
    try:
        return get_profile(value)
    except ProfileError as e:
        raise exits.fail(str(e), exits.EXIT_BAD_INPUT)


def _clock(t_s: float) -> str:
    t = int(round(max(t_s, 0.0)))
    return f"{t // 3600:d}:{t // 60 % 60:02d}:{t % 60:02d}"


def _span(s: float) -> str:
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600} h {s // 60 % 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s} s"


def _where(place) -> str:
    if place is None:
        return ""
    if place.name:
        return f"near {place.name} ({place.distance_km:.1f} km)"
    return f"{place.lat_deg:.5f}, {place.lon_deg:.5f}"


def _figure(e: dict) -> str:
    return e.get("label") or ""


def render_text(report: TripReport, ev: Evaluation, stored: dict[tuple[str, int], dict] | None = None) -> str:
    """The trip as text; `stored`: the store's event rows by (kind, index), so each event line
    shows its id and review."""
    from transport.profiles import event_list

    lines = []
    start = ms_to_iso(report.start_utc_ms)
    lines.append(
        f"trip: {_span(report.duration_s)} ({_span(report.recorded_s)} recorded in {len(report.segments)} "
        f"segment(s))" + (f", from {start}" if start else "")
    )
    c = ev.counts
    lines.append(
        f"profile {ev.profile.name}: {ev.verdict.upper()} ({c['high']} high, {c['medium']} medium, {c['low']} low, "
        f"{c['excursions']} excursion(s), {c['info']} data issue(s))"
    )
    lines.append("")
    lines.append("legs:")
    for leg in report.legs:
        dist = f"{leg.distance_m / 1000.0:6.1f} km" if np.isfinite(leg.distance_m) and leg.distance_m > 0 else " " * 9
        speed = (
            f"mean {leg.mean_speed_mps:4.1f} max {leg.max_speed_mps:4.1f} m/s"
            if leg.mode not in ("rest",) and np.isfinite(leg.max_speed_mps)
            else ""
        )
        lines.append(
            f"  {_clock(leg.start_s)}  {leg.mode:<8} {_span(leg.duration_s):>14}  {dist}  {speed:<27} "
            f"conf {leg.confidence:.2f}"
        )
    lines.append("")
    lines.append(f"stops ({len(report.stops)}):")
    for s in report.stops:
        lines.append(f"  {_clock(s.start_s)}  {_span(s.duration_s):>14}  {_where(s.place)}")
    lines.append("")
    events = event_list(report, ev)
    lines.append(f"events ({len(events)}):")
    for e in events:
        a = e["assessment"]
        row = (stored or {}).get((e["kind"], a["index"]))
        mark = "" if row is None else f"#{row['id']:<5} " + ("reviewed " if row["reviewed"] else "")
        note = f"  note: {row['review_note']}" if row and row["review_note"] else ""
        lines.append(
            f"  {_clock(e['t_s'])}  {mark}{e['kind']:<13} {a['severity']:<6} {a['verdict']:<12} {_figure(e)}{note}"
        )
    for x in ev.excursions:
        lines.append(
            f"  {_clock(x.start_s)}  {x.kind:<13} high   fail         {x.extreme:.0f} {x.unit} beyond "
            f"{x.limit:g} {x.unit} for {_span(x.duration_s)}"
        )
    return "\n".join(lines)


def _from_dump(dump: Path, calibration: Path | None, config: DetectionConfig) -> TripReport:
    from fusion.pipeline import FusionInputError, fuse_segment
    from transport import detect
    from transport.sources import segments_from_dump

    cal = read_calibration(calibration) if calibration is not None else None
    parsed = read_dump(dump)
    segments = [s for s in parsed.segments if s.n_records > 0]
    if not segments:
        raise exits.fail(f"{dump}: the dump has no sensor records", exits.EXIT_BAD_INPUT)
    fused = []
    for seg in segments:
        try:
            fused.append(fuse_segment(seg, cal))
        except FusionInputError as e:
            raise exits.fail(f"{dump}: segment {seg.segment_index}: {e}", exits.EXIT_BAD_INPUT)
    return detect(segments_from_dump(segments, fused), config)


def _from_csv(path: Path, acc_range_g: float | None, config: DetectionConfig) -> TripReport:
    from fusion.csv_io import CsvInputError, read_samples_csv
    from fusion.pipeline import FusionInputError, fuse
    from transport import detect
    from transport.sources import segment_from_samples

    try:
        samples = read_samples_csv(path)
        fused = fuse(samples)
    except (CsvInputError, FusionInputError) as e:
        raise exits.fail(f"{path}: {e}", exits.EXIT_BAD_INPUT)
    if len(samples) < 2:
        raise exits.fail(f"{path}: at least two samples are needed", exits.EXIT_BAD_INPUT)
    return detect([segment_from_samples(samples, fused, acc_range_g=acc_range_g)], config)


def _stored(ctx: typer.Context, dump_id: int, data_dir: Path | None, profile: str | None, as_json: bool) -> None:
    """A dump's trip as the store keeps it (detected by the worker after fusion)."""
    from backend.cli_options import open_application, settings_from
    from backend.permissions import Actor
    from backend.usecases import trips

    settings = settings_from(data_dir)
    application = open_application(settings, ctx)
    from backend.errors import NotFound

    try:
        with exits.refusals():
            try:
                view = trips.dump_trip(application, Actor.cli(), dump_id, _profile(profile) if profile else None)
            except NotFound as exc:
                raise NotFound(f"{exc.message} in {settings.data_dir}") from None
    finally:
        application.close()
    if as_json:
        events = [{k: v for k, v in e.items() if k != "detail"} | {"figures": e["detail"]} for e in view.events]
        doc = {
            "dump_id": dump_id,
            "report": view.report.as_dict(),
            "evaluation": view.evaluation.as_dict(),
            "events": events,
        }
        typer.echo(json.dumps(doc, indent=1, allow_nan=False))
        return
    typer.echo(f"dump {dump_id} (board {view.dump['board_serial']}), detected {view.trip['detected_at']}")
    typer.echo(render_text(view.report, view.evaluation, {(e["kind"], e["kind_index"]): e for e in view.events}))


def events_command(
    ctx: typer.Context,
    dump: Path | None = typer.Argument(None, help="flash image (as downloaded or uploaded)"),
    csv_in: Path | None = typer.Option(None, "--csv", help="samples in SI units at any rate (columns: docs/fusion.md)"),
    dump_id: int | None = typer.Option(
        None, "--dump-id", help="a stored dump's trip, as the worker detected it (see --data-dir)", min=1
    ),
    data_dir: Path | None = DataDir,
    profile: str | None = typer.Option(
        None,
        "--profile",
        help="fragile, standard, robust, or a profile JSON file (default: standard; --dump-id: the board's)",
    ),
    as_json: bool = typer.Option(False, "--json", help="the whole report and its evaluation as JSON"),
    calibration: Path | None = typer.Option(None, "--calibration", help="board calibration JSON (dumps only)"),
    acc_range_g: float | None = typer.Option(
        None,
        "--acc-range-g",
        min=0.1,
        help="the CSV logger's accelerometer range (default: clipping is recognised in the data)",
    ),
    place_names: bool = typer.Option(
        True, "--place-names/--no-place-names", help="name the nearest place (offline gazetteer)"
    ),
) -> None:
    """Legs, stops, shocks, drops, tilts and data issues of a trip, judged by an event profile."""
    from transport import DetectionConfig, evaluate
    from transport.profiles import event_list

    if sum(x is not None for x in (dump, csv_in, dump_id)) != 1:
        raise exits.fail("give one of a DUMP file, --csv SAMPLES.csv or --dump-id ID", exits.EXIT_USAGE)
    if dump_id is not None:
        if calibration is not None or acc_range_g is not None:
            raise exits.fail(
                "--dump-id reads the stored trip: --calibration and --acc-range-g do not apply", exits.EXIT_USAGE
            )
        _stored(ctx, dump_id, data_dir, profile, as_json)
        return
    if data_dir is not None:
        raise exits.fail("--data-dir applies to --dump-id; a DUMP file or a CSV is read as it is", exits.EXIT_USAGE)
    if dump is not None and acc_range_g is not None:
        raise exits.fail("--acc-range-g applies to CSV samples; a dump's board says its own range", exits.EXIT_USAGE)
    if csv_in is not None and calibration is not None:
        raise exits.fail("--calibration applies to dumps; CSV samples are already in SI units", exits.EXIT_USAGE)
    src = dump if dump is not None else csv_in
    if not src.exists():
        raise exits.fail(f"{src}: no such file", exits.EXIT_NOT_FOUND)
    if src.is_dir():
        raise exits.fail(f"{src}: is a directory", exits.EXIT_BAD_INPUT)
    prof = _profile(profile or "standard")
    config = DetectionConfig(place_names=place_names)
    report = _from_dump(dump, calibration, config) if dump is not None else _from_csv(csv_in, acc_range_g, config)
    ev = evaluate(report, prof)
    if as_json:
        doc = {
            "source": str(src),
            "report": report.as_dict(),
            "evaluation": ev.as_dict(),
            "events": event_list(report, ev),
        }
        typer.echo(json.dumps(doc, indent=1, allow_nan=False))
        return
    typer.echo(render_text(report, ev))


def register(app: typer.Typer) -> None:
    app.command("events")(events_command)
