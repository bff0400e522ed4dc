"""A one-page report of one run (Markdown and HTML): parameters, forces with peaks, flow snapshots, performance.

Usage: python postprocessing/report.py RUN_DIR [--times T ...] [--out RUN_DIR/report.md] [--no-html]
                                       [--animation] [--regenerate] [--window 0.1] [--threshold 0.5]
Writes RUN_DIR/report.md (and report.html beside it) with every image embedded by a path relative to
the report. Images that are missing are made first by the other scripts (postprocessing/plot_forces.py
-> RUN_DIR/forces.png, postprocessing/snapshots.py -> RUN_DIR/snapshots/, and with --animation
postprocessing/animate.py -> RUN_DIR/animation_girder.gif); --regenerate remakes them all.
Snapshot times: --times, or else the bore's arrival, the peaks of the 0.1 s drag and lift averages and
the paper's camera instant 1.6 s (those within the run), each drawn from the nearest output file.
Reads only the run's output files.
"""
import argparse
import html
import json
import os
from pathlib import Path

import plot_forces
import run_geometry
import snapshots

PAPER_CAMERA_TIME = 1.6  # s: the paper compares the flow with the camera frame 1.6 s after the gate opens


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _rel(path, base):
    return Path(os.path.relpath(path, base)).as_posix()


def default_times(summary):
    """The instants worth a picture: arrival, peak drag, peak and lowest lift, the paper's 1.6 s."""
    times = [summary["arrival_time_s"], summary["drag_avg_max"][1], summary["lift_avg_max"][1],
             summary["lift_avg_min"][1]]
    end = summary["end_time_s"] or 0.0
    if PAPER_CAMERA_TIME <= end:
        times.append(PAPER_CAMERA_TIME)
    return sorted({round(t, 6) for t in times if t is not None})


def ensure_images(run_dir, times=None, animation=False, regenerate=False, window=0.1,
                  threshold=plot_forces.IMPACT_FORCE):
    """Make whatever image the report needs and is missing. Returns (forces.png, [(time, {view: png})], gif)."""
    run_dir = Path(run_dir)
    forces_png = run_dir / "forces.png"
    summary = None
    if (run_dir / "forces.csv").exists():
        if regenerate or not forces_png.exists():
            plot_forces.plot([run_dir], forces_png, window, threshold)
        summary = plot_forces.summarise_forces(run_dir, window, threshold)
    else:
        forces_png = None
    shots = []
    gif = None
    if list((run_dir / "particles").glob("particles_*.h5")):
        files = snapshots.output_files(run_dir)
        wanted = times or (default_times(summary) if summary else None)
        chosen = snapshots.nearest_outputs(files, wanted) if wanted else snapshots.spread(files, 4)
        description = snapshots.read_snapshot(chosen[0][1])["description"]
        views = list(snapshots.views_for(description, ["flume", "girder"]))
        out_dir = run_dir / "snapshots"
        shots = [(t, {v: out_dir / snapshots.snapshot_name(t, v) for v in views}) for t, _ in chosen]
        if regenerate or not all(p.exists() for _, pngs in shots for p in pngs.values()):
            # all at once, so that they share one colour scale
            snapshots.render_snapshots(run_dir, [t for t, _ in chosen], out_dir, views)
        if animation:
            import animate
            gif = run_dir / f"animation_{'girder' if 'girder' in views else 'flume'}.gif"
            if regenerate or not gif.exists():
                gif = animate.animate(run_dir, gif, "girder" if "girder" in views else "flume")
        else:
            existing = sorted(run_dir.glob("animation_*.gif"))
            gif = existing[0] if existing else None
    return forces_png, shots, gif, summary


def blocks_for(run_dir, forces_png, shots, gif, summary, base):
    """The report as a list of blocks: ("h1"|"h2"|"p", text), ("table", header, rows), ("img", path, alt)."""
    run_dir = Path(run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    case = record["case"]
    name = case["case"]["name"]
    b = [("h1", f"Run report: {name}")]
    description = case["case"].get("description")
    b.append(("p", f"{description + '. ' if description else ''}Status **{record.get('status', '?')}** at "
                   f"t = {record.get('time', float('nan')):.4g} s; case file `{record.get('case_file', '?')}`, "
                   f"parsph {record.get('parsph_version', '?')}; run directory `{run_dir}`."))

    b.append(("h2", "Parameters"))
    # a section is a table, or (the [[gauges]]) a list of tables
    rows = [[f"[[{section}]]" if isinstance(values, list) else f"[{section}]",
             ", ".join(f"{k} = {_fmt(v)}" for k, v in table.items())]
            for section, values in case.items() for table in (values if isinstance(values, list) else [values])]
    b.append(("table", ["section", "values (resolved, defaults included)"], rows))
    derived = record.get("derived", {})
    units = {"smoothing_length": "m", "sound_speed_c0": "m/s", "tait_B": "Pa", "repulsion_strength_D": "m^2/s^2",
             "max_speed_bound": "m/s"}
    if derived:
        b.append(("table", ["derived", "value"],
                  [[k, f"{_fmt(v)} {units.get(k, '')}".strip()] for k, v in derived.items()]))

    b.append(("h2", "Forces on the girder"))
    if summary:
        span = case["geometry"].get("span")
        girder = run_geometry.girder_box(run_geometry.from_record(record))
        girder_face = girder[0] if girder else float("nan")
        w = summary["window_s"]

        def when(t):
            return "never" if t is None else f"{t:.3f} s"

        b.append(("p", f"Bore arrival {when(summary['arrival_time_s'])} "
                       f"(first |Fx| > {summary['threshold_Nm']:g} N/m sustained over the next 0.1 s on average: "
                       f"{when(summary['impact_time_s'])}; "
                       f"surge front at the girder's face x = {girder_face:g} m: "
                       f"{when(summary['front_arrival_time_s'])})."))
        rows = []
        for key, what in (("drag_avg_max", f"drag Fx, {w:g} s average, max"),
                          ("lift_avg_max", f"lift Fy, {w:g} s average, max"),
                          ("lift_avg_min", f"lift Fy, {w:g} s average, min"),
                          ("drag_raw_max", "drag Fx, raw, max"), ("lift_raw_max", "lift Fy, raw, max"),
                          ("lift_raw_min", "lift Fy, raw, min")):
            value, t = summary[key]
            rows.append([what, f"{value:.2f}", f"{value * span:.3f}" if span else "", f"{t:.3f}"])
        b.append(("table", ["quantity", "N/m", f"N (span {span:g} m)" if span else "N", "at t [s]"], rows))
    else:
        b.append(("p", "No forces.csv (no girder in this case)."))
    if forces_png:
        b.append(("img", _rel(forces_png, base), "drag and lift on the girder"))

    b.append(("h2", "Flow"))
    if shots:
        b.append(("p", "Water particles coloured by speed (one scale for all pictures); walls black, gate grey, "
                       "girder red. Each picture is the output file nearest the time asked for."))
        for t, pngs in shots:
            b.append(("p", f"**t = {t:.3f} s**"))
            for view, png in pngs.items():
                b.append(("img", _rel(png, base), f"t = {t:.3f} s, {'whole flume' if view == 'flume' else 'girder'}"))
        if gif:
            b.append(("img", _rel(gif, base), "animation of the bore past the girder"))
    else:
        b.append(("p", "No particle output (particles/particles_*.h5) in this run."))

    b.append(("h2", "Performance"))
    pss = record.get("particle_steps_per_second")
    particles = record.get("particles", {})
    rows = [["steps", _fmt(record.get("steps"))], ["force evaluations", _fmt(record.get("force_evaluations"))],
            ["simulated time [s]", _fmt(record.get("time"))],
            ["wall time stepping [s]", _fmt(record.get("wall_seconds_stepping"))],
            ["wall time total [s]", _fmt(record.get("wall_seconds_total"))],
            ["particle-steps per second", f"{pss:.3g}" if pss else "n/a"],
            ["ranks x Numba threads", f"{record.get('ranks', '?')} x {record.get('numba_threads', '?')}"],
            *[[f"particles: {k.replace('_', ' ')}", _fmt(v)] for k, v in particles.items()]]
    b.append(("table", ["quantity", "value"], rows))
    return b


def to_markdown(blocks):
    out = []
    for block in blocks:
        kind = block[0]
        if kind == "h1":
            out.append(f"# {block[1]}")
        elif kind == "h2":
            out.append(f"## {block[1]}")
        elif kind == "p":
            out.append(block[1])
        elif kind == "table":
            def cell(text):
                return str(text).replace("|", "\\|")

            out.append("| " + " | ".join(cell(h) for h in block[1]) + " |")
            out.append("|" + "---|" * len(block[1]))
            out += ["| " + " | ".join(cell(c) for c in row) + " |" for row in block[2]]
        elif kind == "img":
            out.append(f"![{block[2]}]({block[1]})")
        out.append("")
    return "\n".join(out)


def to_html(blocks, title):
    def inline(text):
        text = html.escape(text)
        parts = text.split("**")
        text = "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))
        parts = text.split("`")
        return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))

    body = []
    for block in blocks:
        kind = block[0]
        if kind in ("h1", "h2", "p"):
            body.append(f"<{kind}>{inline(block[1])}</{kind}>")
        elif kind == "table":
            head = "".join(f"<th>{inline(str(h))}</th>" for h in block[1])
            rows = "".join("<tr>" + "".join(f"<td>{inline(str(c))}</td>" for c in row) + "</tr>" for row in block[2])
            body.append(f"<table><tr>{head}</tr>{rows}</table>")
        elif kind == "img":
            body.append(f'<figure><img src="{html.escape(block[1])}" alt="{html.escape(block[2])}">'
                        f"<figcaption>{html.escape(block[2])}</figcaption></figure>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto}img{max-width:100%}"
             "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:2px 6px}"
             "figure{margin:8px 0}figcaption{font-size:85%;color:#555}")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def write_report(run_dir, out=None, times=None, html_too=True, animation=False, regenerate=False, window=0.1,
                 threshold=plot_forces.IMPACT_FORCE):
    """Make missing images, write the report; returns [report.md, report.html]."""
    run_dir = Path(run_dir)
    out = Path(out) if out else run_dir / "report.md"
    forces_png, shots, gif, summary = ensure_images(run_dir, times, animation, regenerate, window, threshold)
    blocks = blocks_for(run_dir, forces_png, shots, gif, summary, out.parent)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(to_markdown(blocks))
    written = [out]
    if html_too:
        page = out.with_suffix(".html")
        page.write_text(to_html(blocks, blocks[0][1]))
        written.append(page)
    return written


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run")
    parser.add_argument("--times", type=float, nargs="+", help="snapshot times [s] (default: see above)")
    parser.add_argument("--out", help="Markdown file (default RUN_DIR/report.md; the HTML goes beside it)")
    parser.add_argument("--no-html", action="store_true", help="write only the Markdown")
    parser.add_argument("--animation", action="store_true", help="also make (and embed) the GIF")
    parser.add_argument("--regenerate", action="store_true", help="remake every image even if it exists")
    parser.add_argument("--window", type=float, default=0.1, help="force average window [s]")
    parser.add_argument("--threshold", type=float, default=plot_forces.IMPACT_FORCE,
                        help="bore arrival: first sustained |Fx| above this [N/m]")
    args = parser.parse_args(argv)
    for path in write_report(args.run, args.out, args.times, not args.no_html, args.animation, args.regenerate,
                             args.window, args.threshold):
        print(path)


if __name__ == "__main__":
    main()
