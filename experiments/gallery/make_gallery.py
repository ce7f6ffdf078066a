"""Run every paper-figure experiment at a chosen size and write docs/figures/*.png and docs/gallery.md.

Usage: python make_gallery.py [--L 20] [--t-end-b 10] [--n-beads 400] [--cycles 5] [--t-end-a 1]
                              [--work DIR] [--only fig2,fig3,...]
Set-up B (Figs. 6, 7) on the L^3 lattice; set-up A (Figs. 3-5) on a bed of --n-beads beads prepared
with --cycles shaking cycles. Each figure's caption in docs/gallery.md states its parameters, its size
and the numbers measured on it (also in WORK/gallery.json and docs/figures/gallery.json). The paper's sizes: L = 200, set-up A
>= 10 000 beads (the lead reruns at scale with these options).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import time
from pathlib import Path

from pendular.io.atomic import atomic_write, write_bytes_atomic

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FIGS = ROOT / "docs" / "figures"


def _script(folder: str, name: str):
    spec = importlib.util.spec_from_file_location(f"gal_{folder}_{name}", ROOT / "experiments" / folder / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _publish(src: str | Path, name: str) -> str:
    dst = FIGS / name
    write_bytes_atomic(dst, Path(src).read_bytes())
    return f"figures/{name}"


def _fig6_from_files(d: Path) -> dict:
    from pendular.analysis.plots import noise_floor
    from pendular.io.results import open_results

    figs = _script("variances_network_vs_meanfield", "plot").main(["--out-dir", str(d)])
    files = sorted(d.glob("*_dtheta*.nc"))
    dss = [open_results(f) for f in files]
    return {"fig6": str(figs[0]),
            "final": {f.stem: {k: float(ds[k].values[-1]) for k in ("sigma_v2", "sigma_p2")} for f, ds in zip(files, dss)},
            "noise_floor": {f.stem: dict(zip(("sigma_v2", "sigma_p2"), noise_floor(ds))) for f, ds in zip(files, dss)}}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, default=20)
    ap.add_argument("--t-end-b", type=float, default=10.0)
    ap.add_argument("--n-beads", type=int, default=400)
    ap.add_argument("--cycles", type=int, default=5)
    ap.add_argument("--t-end-a", type=float, default=1.0)
    ap.add_argument("--work", default=str(HERE / "results"))
    ap.add_argument("--only", default="fig2,fig3,fig4,fig5,fig6,fig7")
    ap.add_argument("--reuse", action="store_true", help="redraw Figs. 3-7 from the files in WORK/figN where a previous run left them")
    args = ap.parse_args(argv)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    FIGS.mkdir(parents=True, exist_ok=True)
    only = set(args.only.split(","))
    gj = work / "gallery.json"
    out: dict = json.loads(gj.read_text()) if gj.exists() else {}
    setup_a = ["--n-beads", str(args.n_beads), "--cycles", str(args.cycles), "--t-end", str(args.t_end_a),
               "--no-progress"]
    B = f"L = {args.L} ({3 * args.L ** 3} bridges)"
    A = f"{args.n_beads} beads, {args.cycles} shaking cycles"

    def done(key, t0, entry):
        # a redraw keeps the run's own time (None where it was not recorded)
        entry["wall_s"] = (out.get(key, {}).get("wall_s") if args.reuse and key != "fig2"
                           else round(time.perf_counter() - t0, 1))
        out[key] = entry
        atomic_write(gj, lambda fh: fh.write(json.dumps(out, indent=1, default=str).encode()))

    if "fig2" in only:
        t0 = time.perf_counter()
        r = _script("fig2_pv", "run").main(["--out-dir", str(work / "fig2")])
        done("fig2", t0, {"png": _publish(r["figure"], "fig2_pv_diagram_dtheta25.png"), "size": "one bridge",
                          "numbers": r["mode_switches"]})
    if "fig3" in only:
        t0 = time.perf_counter()
        if args.reuse and (work / "fig3" / "summary.json").exists():   # redraw from the files
            r = json.loads((work / "fig3" / "summary.json").read_text())
            r["figure"] = str(_script("setup_a_relaxation", "plot").main(["--out-dir", str(work / "fig3")]))
        else:
            r = _script("setup_a_relaxation", "run").main(setup_a + ["--out-dir", str(work / "fig3")])
        done("fig3", t0, {"png": _publish(r["figure"], "fig3_setup_a_binned_relaxation_dtheta25_inset0.png"),
                          "size": A, "numbers": {"bed": r["bed"], "mf_deviation_early": r.get("mf_deviation_early"),
                                                 "runs": r["runs"]}})
    if "fig4" in only:
        t0 = time.perf_counter()
        if args.reuse and (work / "fig4" / "summary.json").exists():   # redraw from the files
            r = json.loads((work / "fig4" / "summary.json").read_text())
            r["figure"] = str(_script("setup_a_rpol", "plot").main(["--out-dir", str(work / "fig4")]))
        else:
            r = _script("setup_a_rpol", "run").main(setup_a + ["--out-dir", str(work / "fig4")])
        done("fig4", t0, {"png": _publish(r["figure"], "fig4_setup_a_final_pdf_vs_rpol.png"), "size": A,
                          "numbers": r["runs"]})
    if "fig5" in only:
        t0 = time.perf_counter()
        if args.reuse and (work / "fig5" / "summary.json").exists():   # redraw from the files
            r = json.loads((work / "fig5" / "summary.json").read_text())
            r["runs"][0]["figure"] = str(_script("setup_a_pdfs", "plot").main(["--out-dir", str(work / "fig5")])[0])
        else:
            r = _script("setup_a_pdfs", "run").main(setup_a + ["--out-dir", str(work / "fig5")])
        done("fig5", t0, {"png": _publish(r["runs"][0]["figure"], "fig5_setup_a_pdfs_theta_classes_dtheta25.png"),
                          "size": A, "numbers": r["runs"]})
    if "fig6" in only:
        t0 = time.perf_counter()
        if args.reuse and len(list((work / "fig6").glob("*_dtheta*.nc"))) == 4:
            r = _fig6_from_files(work / "fig6")
        else:
            r = _script("variances_network_vs_meanfield", "run").main(
                ["--L", str(args.L), "--t-end", str(args.t_end_b), "--dtheta", "0,25", "--out-dir",
                 str(work / "fig6"), "--no-progress"])
        done("fig6", t0, {"png": _publish(r["fig6"], "fig6_setup_b_variances_nw_vs_mf_dtheta0_25.png"),
                          "size": B, "numbers": {"final": r["final"], "noise_floor": r["noise_floor"]}})
    if "fig7" in only:
        t0 = time.perf_counter()
        if args.reuse and len(list((work / "fig7").glob("network_dtheta*.nc"))) == 5:
            table = _script("sweep_dtheta", "plot").main(["--out-dir", str(work / "fig7")])
            r = {"fig7": str(work / "fig7" / "fig7_sigma_v2_vs_dtheta.png"), "plateau_check": table}
        else:
            r = _script("sweep_dtheta", "run").main(["--L", str(args.L), "--t-end", str(args.t_end_b), "--out-dir",
                                                     str(work / "fig7"), "--no-progress"])
        done("fig7", t0, {"png": _publish(r["fig7"], "fig7_setup_b_sigma_v2_vs_dtheta.png"), "size": B,
                          "numbers": r["plateau_check"]})
    write_markdown(out, args)
    atomic_write(FIGS / "gallery.json", lambda fh: fh.write(json.dumps(out, indent=1, default=str).encode()))
    return out


def _fmt(x, p=3):
    return f"{x:.{p}g}" if isinstance(x, (int, float)) else str(x)


def write_markdown(out: dict, args) -> Path:
    """docs/gallery.md: each figure with a caption giving its parameters, size and measured numbers."""
    cmd = (f"python experiments/gallery/make_gallery.py --L {args.L} --t-end-b {args.t_end_b:g} "
           f"--n-beads {args.n_beads} --cycles {args.cycles} --t-end-a {args.t_end_a:g}")
    lines = ["# Gallery: the paper's figures as experiments", "",
             "Reduced-size versions, made with", "", f"    {cmd}", "",
             "Common parameters: theta_r = 7°, rkc integrator, rtol = 1e-4, seed 1. Set-up B: periodic simple "
             "cubic lattice of touching unit beads, exponential start volumes with <V> = 0.02 R0^3, every bridge "
             "advancing at theta_a. Set-up A: a shaken and settled bed (the experiments' `config.toml`: W = 0.02, "
             "Gamma = 3, 50 Hz), T0 = 2.1e5 s. Times in T0 (set-up B) or seconds (set-up A). Grey bands: "
             "below the integrator's resolution, (atol + rtol <V>)^2 for sigma_v^2 and (rtol |<P>|)^2 for "
             "sigma_p^2; curves are drawn faint there. The paper's sizes are L = 200 and beds of >= 10 000 "
             "beads; these figures are smaller, as stated in each caption. Set-up A (Figs. 3-5) took about 18 min "
             "together on 2 shared cores (mostly bed preparation).", ""]
    caps = {
        "fig2": ("Fig. 2: P-V diagram of one bridge (touching beads, S = 0, dtheta = 25°) driven through a "
                 "volume cycle; advancing (red), pinned (green), receding (blue) path with arrows in the driving "
                 "direction, sliding branches at theta_a (dashed) and theta_r (dotted) on top."),
        "fig3": ("Fig. 3: set-up A binned relaxation: mean volume of the bridges of each initial-volume bin "
                 "(legend: V(0) range, bridge count) against time in seconds, network (dashed) vs mean field "
                 "(solid) at dtheta = 25°; inset: network at dtheta = 0."),
        "fig4": ("Fig. 4: set-up A final volume PDFs (V / <V>, equal-count bins) at dtheta = 0 for several "
                 "polydispersities r_pol; inset: sigma_v(t_end) against r_pol."),
        "fig5": ("Fig. 5: set-up A, network, dtheta = 25°: (a) volume PDFs at several times on bins chosen per "
                 "time; (b) <theta> against V with theta_r, theta_a; (c) the contact-angle classes (theta within "
                 "the class width of theta_a, between, near theta_r) against time."),
        "fig6": ("Fig. 6: set-up B, sigma_p^2 (left) and sigma_v^2 (right), network (dashed) vs mean field "
                 "(solid), dtheta = 0 and 25°; insets: linear axes at early times."),
        "fig7": ("Fig. 7: set-up B, network, sigma_v^2(t) for dtheta = 0, 4, 8, 15, 25°; inset: the plateau "
                 "sigma_v^2(inf) against dtheta (each curve checked: |late slope| <= 0.01 over the last decade) "
                 "with the fitted power law (standard error from the covariance) and a dtheta^3 guide."),
    }
    for key in ("fig2", "fig3", "fig4", "fig5", "fig6", "fig7"):
        e = out.get(key)
        if not e:
            continue
        made = f" Made in {e['wall_s']} s." if e.get("wall_s") else ""
        lines += [f"![{key}]({e['png']})", "", f"*{caps[key]} Size: {e['size']}.{made}*", ""]
        n = e["numbers"]
        if key == "fig7":
            rows = ", ".join(f"{r['dtheta_deg']:g}°: {_fmt(r['sigma_v2_end'])} (slope {_fmt(r['late_slope'], 2)}"
                             f"{'' if r['plateau'] else ', NO plateau'}{', below floor' if r['below_floor'] else ''})"
                             for r in n["runs"])
            f = n.get("fit")
            fit = (f"exponent {f['exponent']:.2f} ± {f['exponent_se']:.2f} ({f['n_points']} points)" if f
                   else f"no fit ({n.get('fit_error')})")
            lines += [f"Measured sigma_v^2(t_end) [R0^6]: {rows}; {fit}; paper: about 3.", ""]
        elif key == "fig6":
            def val(k, v, q):
                fl = n["noise_floor"][k][q]
                return f"< {_fmt(fl, 2)} (noise floor)" if v[q] < fl else _fmt(v[q])

            lines += ["Measured at t_end: " + "; ".join(
                f"{k}: sigma_v^2 = {val(k, v, 'sigma_v2')}, sigma_p^2 = {val(k, v, 'sigma_p2')}" for k, v in
                sorted(n["final"].items())) + ".", ""]
        elif key == "fig4":
            lines += ["Measured sigma_v^2(t_end) [R0^6]: " + ", ".join(
                f"r_pol = {r['r_pol']:g}: {_fmt(r['sigma_v2_end'])}" for r in n) + ".", ""]
        elif key == "fig5":
            r = n[0]
            lines += [f"Measured final mode fractions (advancing, pinned, receding): "
                      f"{', '.join(_fmt(x, 2) for x in r['fractions_end'])}.", ""]
        elif key == "fig3":
            lines += ["Measured early MF-NW deviation of the bin means / <V>: " + ", ".join(
                f"dtheta = {k}°: {_fmt(v['max_dev_over_meanV'], 2)} (t <= {_fmt(v['t_max'], 2)} T0)"
                for k, v in (n.get("mf_deviation_early") or {}).items()) + ".", ""]
        elif key == "fig2":
            lines += ["Mode switches: " + "; ".join(f"V = {_fmt(m['V'])} R0^3, P = {_fmt(m['P'])} γ/R0 → mode "
                                                    f"{m['to_mode']:+d}" for m in n) + ".", ""]
    lines += beyond_the_paper()
    text = "\n".join(lines)
    return atomic_write(ROOT / "docs" / "gallery.md", lambda fh: fh.write(text.encode()))


def beyond_the_paper() -> list[str]:
    """The entries of experiments that go beyond the paper's figures, each kept by its experiment as
    ``experiments/<name>/gallery_entry.md`` (image link relative to docs/, caption), in folder order.
    They are made by their own scripts, so regenerating the paper's figures keeps them."""
    lines: list[str] = []
    for f in sorted((ROOT / "experiments").glob("*/gallery_entry.md")):
        lines += [f.read_text().strip(), ""]
    return lines


if __name__ == "__main__":
    main()
