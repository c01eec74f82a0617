"""`mrec fuse`: a flash dump or an SI sample CSV to a CSV of attitude, altitude, airspeed and track."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import typer

from backend import exits
from backend.command_inputs import read_calibration, read_dump

# fusion (numba) is imported where the command runs: every `mrec` command imports this module


def _write(out: Path, result: dict, columns: list[str]) -> None:
    from fusion.csv_io import write_result_csv

    try:
        write_result_csv(out, result, columns)
    except OSError as e:
        raise exits.fail(f"{out}: cannot write: {e.strerror or e}", exits.EXIT_IO)


def _fuse_csv_in_chunks(csv_in: Path, out: Path, forward_only: bool) -> None:
    """Read, fuse and write a chunk at a time: memory stays flat however long the file. Smoothed
    (fusion.windowed: the batch path over overlapping windows, a fixed-lag smoother) or forward
    only (fusion.chunked: the live filter). The result goes to OUT.part first and replaces OUT
    only when the whole file was fused, so a refused row (named by its line) leaves no
    half-written result and an earlier OUT intact. Smoothed with a pitot (dp and pressure
    columns) the file is read twice: a first pass learns the airspeed's zero from every still
    period of the file (fusion.windowed.learn_dp_zero_in_chunks), which no window sees."""
    from fusion.chunked import ChunkedFusion
    from fusion.csv_io import CsvInputError, iter_sample_chunks, streamed_columns, write_result_rows
    from fusion.pipeline import FusionInputError
    from fusion.windowed import fuse_in_windows, lag_for, learn_dp_zero_in_chunks

    part = out.with_name(out.name + ".part")
    pitot = not forward_only and _has_pitot(csv_in)
    cols: list[str] = []
    decided: list = []  # the parameters the first window decided from the data (smoothed only)
    rows = 0

    def chunks():
        for chunk in iter_sample_chunks(csv_in):
            if not cols:
                cols.extend(streamed_columns(chunk))
            yield chunk

    fusion = None
    try:
        if forward_only:
            fusion = ChunkedFusion()
            results = (fusion.push(chunk) for chunk in chunks())
        else:
            dp_zero = learn_dp_zero_in_chunks(iter_sample_chunks(csv_in)) if pitot else None
            results = fuse_in_windows(chunks(), lag_s=lag_for(pitot), dp_zero=dp_zero, decided=decided.append)
        with open(part, "w", newline="", encoding="utf-8") as handle:
            for result in results:
                if rows == 0:
                    handle.write(",".join(cols) + "\n")
                write_result_rows(handle, result, cols)
                rows += len(result["t_s"])
        os.replace(part, out)
    except (CsvInputError, FusionInputError) as e:
        part.unlink(missing_ok=True)
        raise exits.fail(f"{csv_in}: {e}", exits.EXIT_BAD_INPUT)
    except OSError as e:
        part.unlink(missing_ok=True)
        raise exits.fail(f"{out}: cannot write: {e.strerror or e}", exits.EXIT_IO)
    how = "forward only" if forward_only else f"smoothed with a {lag_for(pitot):g} s lag"
    typer.echo(f"{out}: {rows} samples (fused in chunks, {how}), columns {', '.join(cols)}")
    if fusion is not None:
        typer.echo(_learnt_gyro_noise(fusion))
    if decided:
        p = decided[0]
        typer.echo(
            f"from the data: motion model {p.motion_model}, gyro noise density "
            f"{math.degrees(p.gyro_noise_density):.3g} deg/s/sqrt(Hz) (docs/fusion.md)"
        )


def _learnt_gyro_noise(fusion) -> str:
    """What the forward filter took for the gyro's noise (fusion.stillness.RestNoise, docs/cli.md)."""
    density = math.degrees(fusion.gyro_noise_density)
    if fusion.gyro_noise_raised_at_s is None:
        return f"gyro noise density {density:.3g} deg/s/sqrt(Hz) as given: standing still it showed no more"
    return (
        f"from the data: gyro noise density {density:.3g} deg/s/sqrt(Hz), learnt at rest after "
        f"{fusion.gyro_noise_raised_at_s:.0f} s (the default before)"
    )


def _has_pitot(csv_in: Path) -> bool:
    """The header names both the differential and the static pressure (what an airspeed needs)."""
    import csv

    try:
        with open(csv_in, newline="", encoding="utf-8-sig") as handle:
            header = next(csv.reader(handle), [])
    except (OSError, UnicodeDecodeError, csv.Error):
        return False  # the reading pass says what is wrong with the file
    names = {h.strip() for h in header}
    return {"diff_pressure_pa", "pressure_pa"} <= names


def fuse_command(
    dump: Path | None = typer.Argument(None, help="flash image (as downloaded or uploaded)"),
    csv_in: Path | None = typer.Option(None, "--csv", help="samples in SI units (columns: docs/fusion.md)"),
    calibration: Path | None = typer.Option(None, "--calibration", help="board calibration JSON (dumps only)"),
    out: Path = typer.Option(..., "--out", help="result CSV to write"),
    forward_only: bool = typer.Option(False, "--forward-only", help="no smoother: the live filter's numbers"),
    segment: int | None = typer.Option(None, "--segment", help="only this segment index of the dump"),
) -> None:
    """Fuse a dump (every segment, a `segment` column first) or a sample CSV into a result CSV."""
    from fusion.csv_io import output_columns
    from fusion.pipeline import FusionInputError, fuse_segment

    if (dump is None) == (csv_in is None):
        raise exits.fail("give either a DUMP file or --csv SAMPLES.csv", exits.EXIT_USAGE)
    src = dump if dump is not None else csv_in
    if not src.exists():
        raise exits.fail(f"{src}: no such file", exits.EXIT_NOT_FOUND)
    if src.is_dir():
        raise exits.fail(f"{src}: is a directory", exits.EXIT_BAD_INPUT)
    if out.exists() and out.resolve() == src.resolve():
        raise exits.fail(f"{out}: refusing to overwrite the input", exits.EXIT_USAGE)
    smooth = not forward_only
    if csv_in is not None:
        if calibration is not None:
            raise exits.fail("--calibration applies to dumps; CSV samples are already in SI units", exits.EXIT_USAGE)
        _fuse_csv_in_chunks(csv_in, out, forward_only)
        return
    cal = read_calibration(calibration) if calibration is not None else None
    parsed = read_dump(dump)
    segments = [s for s in parsed.segments if s.n_records > 0 and (segment is None or s.segment_index == segment)]
    if not segments:
        what = f"segment {segment}" if segment is not None else "any sensor records"
        raise exits.fail(
            f"{dump}: the dump has no {what}", exits.EXIT_NOT_FOUND if segment is not None else exits.EXIT_BAD_INPUT
        )
    parts = []
    for seg in segments:
        try:
            res = fuse_segment(seg, cal, smooth=smooth)
        except FusionInputError as e:
            raise exits.fail(f"{dump}: segment {seg.segment_index}: {e}", exits.EXIT_BAD_INPUT)
        res["segment"] = np.full(len(res["t_s"]), float(seg.segment_index))
        parts.append(res)
    keys = set(parts[0])
    combined = {k: np.concatenate([p[k] for p in parts]) for k in keys}
    cols = ["segment"] + output_columns(combined)
    _write(out, combined, cols)
    typer.echo(f"{out}: {len(segments)} segment(s), {len(combined['t_s'])} records, columns {', '.join(cols)}")


def register(app: typer.Typer) -> None:
    app.command("fuse")(fuse_command)
