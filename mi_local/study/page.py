"""``report.html``: the page laid out from the report's sections.

The answers come first (each experiment's question and one-sentence answer), the
details, tables and figures fold under them, and each image pair is a comparison
viewer (``assets/viewer.js``, data from :mod:`mi_local.study.viewer`). Every table
is also kept as CSV (:attr:`Page.csv`, written by the report beside the page).
Static assets (``assets/report.css``, ``assets/viewer.js``) are copied, not inlined.
"""

from __future__ import annotations

import csv
import html
import io as _io
import math
import re
from collections.abc import Callable

from mi_local.study.bias import EQUIVALENCE_MARGIN
from mi_local.study.findings import MAPPINGS, fmt_t

#: the files of ``mi_local/study/assets`` a report folder gets
ASSETS = ("report.css", "viewer.js")
COLORMAPS = "colormaps.js"

def fmt_g(v) -> str:
    """A number to 3 significant digits (HTML-escaped text otherwise)."""
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "nan"
        return "0" if v == 0 else f"{v:.3g}"
    return html.escape(str(v))


_INLINE = re.compile(r"``(.+?)``|`([^`]+?)`|\*\*(.+?)\*\*|(?<![\w*])\*([^*\s][^*]*?)\*(?!\w)")


def rst_inline(text: str) -> str:
    """reStructuredText inline markup (the experiments' docstrings) as HTML: ````x````
    and ```x``` as code, ``**x**`` bold, ``*x*`` italic; everything else escaped."""
    out, last = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[last:m.start()]))
        code, role, bold, ital = m.groups()
        out.append(f"<code>{html.escape(code or role)}</code>" if (code or role) else
                   f"<b>{html.escape(bold)}</b>" if bold else f"<i>{html.escape(ital)}</i>")
        last = m.end()
    return "".join(out) + html.escape(text[last:])


def anchor(*names: str) -> str:
    return html.escape("-".join(names).replace(" ", "_"))


def _plain(cell) -> str:
    """A table cell's HTML as the text a CSV holds."""
    return html.unescape(re.sub(r"<[^>]+>", "", str(cell))).strip()


class Page:
    """One page being laid out; ``csv`` collects each table's CSV (path -> text)."""

    def __init__(self, finding: Callable[[dict], str]):
        self.finding = finding
        self.csv: dict[str, str] = {}

    # ------------------------------------------------------------ pieces

    def table(self, head: list[str], rows: list[list], name: str,
              left: int | set[int] = 1) -> str:
        """An HTML table with a link to the same table as ``tables/NAME.csv``."""
        lefts = set(range(left)) if isinstance(left, int) else left
        stem, n = re.sub(r"[^A-Za-z0-9_.-]+", "_", name), 2
        path = f"tables/{stem}.csv"
        while path in self.csv:
            path, n = f"tables/{stem}_{n}.csv", n + 1
        buf = _io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(head)
        writer.writerows([_plain(c) for c in row] for row in rows)
        self.csv[path] = buf.getvalue()
        out = ["<div class='tablewrap'><table><tr>" + "".join(
            f"<th class='l'>{html.escape(h)}</th>" if i in lefts else f"<th>{html.escape(h)}</th>"
            for i, h in enumerate(head)) + "</tr>"]
        for row in rows:
            out.append("<tr>" + "".join(
                f"<td class='l'>{c}</td>" if i in lefts else f"<td>{c}</td>"
                for i, c in enumerate(row)) + "</tr>")
        return ("\n".join(out) + f"</table></div><div class='csv'><a href='{path}'>CSV</a></div>")

    @staticmethod
    def figure(fig: dict, image: bool = False) -> str:
        """A plot (or, ``image``, a rendered image shown large and unsmoothed)."""
        src = html.escape(fig["path"])
        more = "".join(f" &middot; <a href='{html.escape(p)}'>{html.escape(k.upper())}</a>"
                       for k, p in sorted(fig.get("formats", {}).items()))
        return (f"<figure><a href='{src}'><img src='{src}' alt='{src}' loading='lazy'"
                + (" class='image'" if image else "") + "></a>"
                f"<figcaption>{html.escape(fig['caption'])}"
                + (f" <span class='csv'>(also{more[8:]})</span>" if more else "")
                + "</figcaption></figure>")

    # ------------------------------------------------------------ viewer

    @staticmethod
    def viewer(im: dict) -> str:
        """One pair's comparison viewer (the contract in the README, "The report page")."""
        key = html.escape(im["key"])
        name = html.escape(im.get("pair", im["key"]), quote=True)
        emp, ref = html.escape(im["empirical"]), html.escape(im["reference"])
        et = im.get("equal_time")
        stats = f"relMSE {im['relmse']:.3g}" + (
            f" &middot; FLIP {im['flip']:.3g}" if im.get("flip") is not None else "")
        sets = "<option value='converged'>converged</option>"
        if et:
            sets += f"<option value='equal_time'>equal time ({fmt_t(et['time'])})</option>"
            stats += (f" &middot; at equal time {fmt_t(et['time'])} (empirical {et['emp_spp']} "
                      f"spp, physical {et['ref_spp']} spp): empirical relMSE "
                      f"{et['emp_relmse']:.3g}, physical {et['ref_relmse']:.3g} (against the "
                      f"physical converged image)")
        h, w = im.get("shape", [1, 1])[:2]
        panel = ("<div class='panel'><div class='panel-title'></div>"
                 "<canvas class='panel-canvas' width='256' height='256'></canvas>{extra}</div>")
        legend = ("<div class='legendrow'><span data-legend-lo></span><canvas class='legend'>"
                  "</canvas><span data-legend-hi></span></div>")
        downloads = " &middot; ".join(
            f"<a href='{html.escape(im[r])}'>{n} PNG</a>" for r, n in
            (("emp", "empirical"), ("ref", "physical"), ("err", "relMSE map")) if im.get(r))
        return (
            f"<div class='viewer' data-viewer='{name}' data-key='{key}' tabindex='0' "
            f"style='--aspect:{w}/{h}' "
            f"aria-label='comparison of {emp} and {ref}'>"
            f"<div class='vhead'><span class='vname'>{html.escape(im['head'])}</span>"
            f"<span class='vstats'>{stats}</span></div>"
            "<div class='controls'>"
            f"<span class='tabs' title='hover to see, click to keep; key f flips'>"
            f"<button type='button' data-show='emp'>A: {emp}</button>"
            f"<button type='button' data-show='ref'>B: {ref}</button></span>"
            f"<label>images <select data-set>{sets}</select></label>"
            "<label>exposure <input type='range' data-exposure min='-10' max='10' step='0.1' "
            "value='0'><span class='val' data-exposure-value></span></label>"
            "<label>gamma <input type='range' data-gamma min='1' max='3' step='0.1' "
            "value='2.2'><span class='val' data-gamma-value></span></label>"
            "<label>channel <select data-channel><option value='-1'>RGB</option>"
            "<option value='0'>R</option><option value='1'>G</option><option value='2'>B"
            "</option><option value='3'>mean</option></select></label>"
            "<label>error <select data-metric><option value='relmse'>relMSE</option>"
            "<option value='abs'>|difference|</option><option value='signed'>signed "
            "difference</option><option value='flip'>FLIP</option></select></label>"
            "<label title='top of the error colour scale, log10'>error max <input "
            "type='range' data-error-scale min='-4' max='2' step='0.05' value='1'></label>"
            "<button type='button' data-reset>reset view</button></div>"
            "<div class='panels'>" + panel.format(extra="") + panel.format(extra="")
            + panel.format(extra=legend) + "</div>"
            "<div class='readout'><span data-px></span>"
            f"<span><b>A: {emp}</b> <span data-value='emp'>-</span></span>"
            f"<span><b>B: {ref}</b> <span data-value='ref'>-</span></span>"
            "<span><b>error</b> <span data-value='err'>-</span></span></div>"
            "<div class='help'>f or hover A/B: flip &middot; wheel or +/-: zoom (all panels) "
            "&middot; drag: pan &middot; double-click or 0: reset &middot; e / E: exposure "
            "&middot; c: channel &middot; m: error metric &middot; t: converged / equal time"
            + (f" &middot; {downloads}" if downloads else "") + "</div></div>")

    # ------------------------------------------------------------ groups

    def group(self, sec: dict, g: dict) -> str:
        name = f"{sec['name']}.{g['name']}"
        parts = []
        if g.get("note"):
            parts.append(f"<p>{rst_inline(g['note'])}</p>")
        parts.extend(self.viewer(im) for im in g.get("images", []) if "key" in im)
        parts.append("<p class='meta'>Each viewer: A the empirical model, B the physical "
                     "one, and their per-pixel error (of A against B in the chosen metric and "
                     "channel). Converged: both models at the converged budget; equal time: "
                     "each after the same render time, from the first seed's progressive "
                     "ladders. Exposure and gamma act on the float pixels.</p>")
        rows = []
        for p in g["pairs"]:
            m, c = p["metrics"], p["convergence"]
            md = ", ".join(f"{d:+.3g}&plusmn;{s:.2g}" for d, s in zip(
                m["mean_diff"], m["mean_diff_se"], strict=True))
            rows.append([html.escape(p["name"]), fmt_g(m["relmse"]),
                         _sq(p["bias_sq"]) if "bias_sq" in p else "-", fmt_g(c["noise_floor"]),
                         fmt_g(m.get("flip")), fmt_g(m["mape"]), md, fmt_g(c.get("slope_own_spp")),
                         fmt_g(c["slope_phys"]), fmt_t(c["time_stops_improving"]),
                         fmt_t(c["time_to_target"]) + (" (extrap.)" if
                                                       c["time_to_target_extrapolated"] else ""),
                         fmt_t(c["time_to_target_ref"]), _speed(p), _timing(c)])
        numbers = [self.table(["pair", "relMSE (converged)", "squared bias [95%] verdict",
                               "noise floor", "FLIP", "MAPE",
                               "mean diff R,G,B ± s.e.", "slope (a) in spp", "slope (b) in time",
                               "stops improving", "emp. to 1%", "phys. to 1%",
                               "time ratio emp./phys. at equal spp [95%]", "timing"], rows,
                              f"{name}.pairs")]
        mapped = [p for p in g["pairs"] if "mapping" in p]
        if mapped:
            numbers.append(self._pair_mappings(name, mapped))
        parts.append("<details class='more' open><summary>Numbers</summary>"
                     + "\n".join(numbers) + "</details>")
        if g["figures"]:
            parts.append("<details class='more' open><summary>Convergence plots</summary>"
                         + "\n".join(self.figure(f) for f in g["figures"]) + "</details>")
        det = []
        for p in g["pairs"]:
            c = p["convergence"]
            rows = [[fmt_t(r["time"]), r["ref_spp"],
                     f"{fmt_g(r['ref_relmse'])} &plusmn; {fmt_g(r['ref_relmse_noise'])}",
                     fmt_g(r["emp_spp"]),
                     f"{fmt_g(r['emp_relmse'])} &plusmn; {fmt_g(r['emp_relmse_noise'])}"
                     + (" *" if r["emp_extrapolated"] else ""), fmt_g(r["difference_95"]),
                     r["winner"]] for r in c["equal_time"]]
            det.append(f"<p><b>{html.escape(p['name'])}</b> ({html.escape(p['empirical'])} vs "
                       f"{html.escape(p['reference'])}; params "
                       f"{html.escape(str(p['params_empirical']))} / "
                       f"{html.escape(str(p['params_reference']))})</p>")
            det.append(self.table(["time budget", "phys. spp", "phys. relMSE ± noise",
                                   "emp. spp", "emp. relMSE vs phys. ± noise", "95% half-width",
                                   "winner"], rows, f"{name}.equal_time.{p['name']}"))
        parts.append("<details class='more'><summary>Equal-time tables</summary><p class='meta'>"
                     "relMSE against the physical converged image; * extrapolated along the "
                     "fitted slope; ± each side's 95% half-width: Student's t on the seeds' "
                     "standard error of relMSE, with half the seeds' spread of time carried "
                     "along the curve; a winner only where the difference exceeds their "
                     "combined half-width, else tie.</p>" + "\n".join(det) + "</details>")
        return "\n".join(parts)

    def _pair_mappings(self, name: str, mapped: list[dict]) -> str:
        keys = [k for k in MAPPINGS if all(k in p["mapping"] for p in mapped)]
        rows = [[html.escape(p["name"])] + [
            f"{p['mapping'][k]['alpha']:.4g} / {_sq(p['mapping'][k]['bias_sq'])}"
            + (" <b>closest</b>" if p["mapping"].get("tied") == [k] else "") for k in keys]
            + [html.escape(", ".join(p["mapping"].get("tied", [])))] for p in mapped]
        m0 = mapped[0]["mapping"]
        return (f"<p class='meta'>The physical roughness at each mapping: alpha / squared "
                f"relative bias [95 %] against the empirical image, estimated as the "
                f"pair's own from the empirical converged parts and as many independent "
                f"physical parts at that alpha ({m0['bias_spp']} spp each; at the "
                f"BRDF-space grid fit the pair's converged parts, so it is the pair's "
                f"squared bias), all weighted by the pair's reference parts. The "
                f"image-space fit is a golden-section search on log alpha over 2.5x either "
                f"way of the best closed-form mapping on the search's own renders "
                f"({m0['search_spp']} spp), and is the best point it evaluated, closed forms "
                f"included. A mapping is the closest only when its paired "
                f"difference from every other lies outside the 95 % interval; otherwise "
                f"the last column lists the tie. The viewers, curves and tables above use "
                f"the BRDF-space grid fit.</p>"
                + self.table(["pair"] + [f"{MAPPINGS[k].replace('the ', '', 1)} alpha / bias^2"
                                         for k in keys] + ["closest (tie)"], rows,
                             f"{name}.mappings"))

    def mapping(self, sec_name: str, m: dict) -> str:
        keys = list(m["fits"])
        image = m.get("image_weighted")
        rows = []
        for i, p in enumerate(m["p"]):
            row = [fmt_g(p)]
            for k in keys:
                own = m["walter"][k.split("/")[0]][i]
                a = m["fits"][k]["alpha"][i]
                row += [fmt_g(own), f"{a:.4g} ({a / own:.2f}x)"]
                if image:
                    a = image["fits"][k]["alpha"][i]
                    row.append(f"{a:.4g} ({a / own:.2f}x)")
            rows.append(row)
        against = ("F = 1 roughconductor" if m.get("int_ior") is None else
                   f"roughdielectric of int_ior {html.escape(str(m['int_ior']))} (eta "
                   f"{m['eta']:.4f}), over its whole BSDF: the grid on both sides of the "
                   f"surface and as many pairs around the Snell direction (the angle from it "
                   f"spaced quadratically) into and out of the interior")
        parts = ["<h3>Exponent to roughness</h3>",
                 f"<p>Grid fit: least squares in BRDF space, cube-root-weighted L2 (Ngan et al. "
                 f"2005) over {m['n_directions']} direction pairs of a Rusinkiewicz grid "
                 f"{m['grid']} (theta_i, theta_o &le; 80&deg;), {m['n_alpha']} alphas per "
                 f"distribution, against {against}. Walter: each model's own mapping, "
                 f"sqrt(2/(p+2)) for a half-vector lobe (blinnphong), sqrt(2/(4p+2)) for a "
                 f"mirror-direction lobe (phong: cos^p(2 theta_h) ~ cos^(4p)(theta_h)), the "
                 f"refracted lobe's equivalent for glossydielectric. Table as CSV: "
                 f"<a href='{html.escape(m['csv'])}'>{html.escape(m['csv'])}</a>.</p>"]
        if image:
            parts.append(
                f"<p>Image-weighted fit: the same least squares over the "
                f"{image['n_directions']} direction pairs this experiment's image sees "
                f"({html.escape(image['scene'])}: one ray per pixel, "
                f"{image['samples_per_pixel']} light samples at each first hit on the object, "
                f"weighted by radiance / pdf; theta_i quartiles "
                f"{', '.join(f'{v:.0f}' for v in image['theta_i_deg'])} deg, theta_o "
                f"{', '.join(f'{v:.0f}' for v in image['theta_o_deg'])} deg).</p>")
        if m.get("int_ior") is None:  # the reasons below are the reflection lobes'
            parts.append(
                "<p>Why the grid fit lies above Walter's: the grid weighs every direction up "
                "to 80&deg; alike, and at oblique angles an F = 1 microfacet lobe's f cos grows "
                "as D G / (4 cos theta_i) while the empirical lobes' albedo falls as cos "
                "theta_i (Phong) or as (p cos^2 theta_i + 2 sin^2 theta_i) / p (Blinn-Phong, "
                "exact; BlinnPhong.lobe_albedo): their normalizations "
                "are exact at normal incidence only. The fit widens alpha to lower the "
                "microfacet peak there. The image-weighted fit sees the directions the image "
                "sees instead.</p>")
        parts.extend(self.figure(f) for f in m["figures"])
        head = ["p"]
        for k in keys:
            head += [f"Walter {k.split('/')[0]}", f"grid fit {k} (vs Walter)"]
            if image:
                head.append(f"image-weighted fit {k} (vs Walter)")
        parts.append(self.table(head, rows, f"{sec_name}.exponent_to_roughness"))
        return "\n".join(parts)

    # ------------------------------------------------------------ sections

    def answer(self, sec: dict, short: bool = False) -> tuple[str, str]:
        """(question, answer) as HTML: the section's own, else its title and findings
        (``short``: no list of a group's findings, for the cards at the top)."""
        question = html.escape(sec.get("question") or sec["title"])
        if sec.get("answer"):
            sentences = re.split(r"(?<=\.)\s+(?=[A-Z])", sec["answer"])
            if short and len(sentences) > 1:  # the card: the answer; the rest under it
                return question, html.escape(sentences[0])
            return question, html.escape(sec["answer"])
        found = [(g["title"], self.finding(g)) for g in sec["groups"]]
        if len(found) == 1:
            return question, html.escape(found[0][1])
        if len(found) > 1 and not short:
            return question, "<ul>" + "".join(
                f"<li><b>{html.escape(t)}</b>: {html.escape(f)}</li>" for t, f in found) + "</ul>"
        if found:
            return question, f"{len(found)} comparisons, each with its finding below."
        first = re.split(r"(?<=\.)\s", sec.get("description", ""), maxsplit=1)[0]
        return question, rst_inline(first)  # no comparison: what the section does

    def section(self, sec: dict) -> str:
        question, answer = self.answer(sec)
        asked = (f"<span class='q'>{question}</span>" if sec.get("question") else "")  # else the h2
        out = [f"<h2 id='{anchor(sec['name'])}'>{html.escape(sec['title'])}</h2>",
               f"<div class='section-answer'>{asked}{answer}</div>"]
        if sec.get("description"):
            out.append("<details class='more'><summary>What was measured</summary>"
                       f"<p>{rst_inline(sec['description'])}</p></details>")
        many = len(sec["groups"]) > 2  # long runs of groups fold; a short section stays open
        for g in sec["groups"]:
            out.append(f"<details class='group' id='{anchor(sec['name'], g['name'])}'"
                       f"{'' if many else ' open'}><summary><b>{html.escape(g['title'])}</b>: "
                       f"{html.escape(self.finding(g))}</summary>{self.group(sec, g)}</details>")
        for b in sec["brdf"]:
            out.append(f"<details class='more'><summary>{html.escape(b['title'])}</summary>"
                       + "".join(self.figure(f) for f in b["figures"]) + "</details>")
        if "mapping" in sec:
            out.append("<details class='more'><summary>Exponent to roughness (the fitted "
                       "mapping)</summary>" + self.mapping(sec["name"], sec["mapping"])
                       + "</details>")
        for t in sec.get("tables", []):
            body = [f"<h3>{html.escape(t['title'])}</h3>"]
            if t["note"]:
                body.append(f"<p>{rst_inline(t['note'])}</p>")
            body.append(self.table(t["columns"], [[html.escape(c) for c in row]
                                                  for row in t["cells"]],
                                   f"{sec['name']}.{t['name']}", left={0, len(t["columns"]) - 1}))
            body.extend(self.figure(f, image=True) for f in t.get("figures", []))
            out.append(f"<details class='more' open><summary>{html.escape(t['title'])}</summary>"
                       + "\n".join(body[1:]) + "</details>")
        comp = ", ".join(f"{html.escape(k)} {fmt_t(v)}" for k, v in sec["compile_seconds"].items()
                         if v is not None)
        out.append(f"<p class='meta'>{sec['renders']} renders; section wall time "
                   f"{fmt_t(sec['wall_seconds'])}; compile time per setup (apart from render "
                   f"times): {comp or 'all cached'}.</p>")
        return "\n".join(out)

    # ------------------------------------------------------------ the page

    def render(self, sections: list[dict], header: dict, summary: list[dict],
               data_scripts: list[str]) -> str:
        h = header
        cards = []
        for sec in sections:
            question, answer = self.answer(sec, short=True)
            cards.append(f"<div class='answer-card'><div class='q'>{question}</div>"
                         f"<div class='a'>{answer}</div>"
                         f"<a class='go' href='#{anchor(sec['name'])}'>details, images and "
                         f"plots</a></div>")
        rows = [[f"<a href='#{anchor(r['experiment'])}'>{html.escape(r['experiment'])}</a>",
                 f"<a href='#{anchor(r['experiment'], r['group'])}'>{html.escape(r['title'])}</a>",
                 fmt_g(r["bias_min"]) if r["bias_min"] == r["bias_max"]
                 else f"{fmt_g(r['bias_min'])} - {fmt_g(r['bias_max'])}",
                 fmt_t(r["time_to_1pct"]), html.escape(r["finding"])] for r in summary]
        out = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
               "<meta name='viewport' content='width=device-width, initial-scale=1'>",
               "<title>mi_local: empirical vs physical</title>",
               "<link rel='stylesheet' href='report.css'></head><body>",
               "<h1>Empirical lighting models against physically based references</h1>",
               f"<p class='meta'>budget <b>{fmt_g(h['budget'])}</b> &middot; {fmt_g(h['date'])}"
               + (f" &middot; wall time {fmt_t(h.get('wall_seconds'))}"
                  if h.get("wall_seconds") else "")
               + f" &middot; mitsuba {fmt_g(h['mitsuba'])} &middot; drjit {fmt_g(h['drjit'])} "
               f"&middot; LLVM {fmt_g(h['llvm'])} &middot; mi_local {fmt_g(h['mi_local'])} "
               f"&middot; {fmt_g(h['variant'])} &middot; {fmt_g(h['cpu'])} ({h['cores']} cores, "
               f"{h['threads']} drjit threads) &middot; Python {fmt_g(h['python'])} &middot; "
               "all numbers in <a href='results.json'>results.json</a></p>",
               "<h2 id='answers'>The answers</h2>", "<div class='answers'>" + "".join(cards)
               + "</div>",
               "<details class='more'><summary>How to read the numbers</summary><p>relMSE is "
               "pbrt's (x-r)^2/(r+0.01)^2, averaged over pixels and channels. The relMSE of the "
               "two models' converged images carries both images' noise; the <i>squared "
               "bias</i> is estimated without it: each converged image is rendered as K "
               "independent parts (part i of both sides with one seed), and the squared bias is "
               "the mean over parts i &lt; j of mean((e_i - r_i)(e_j - r_j) / (w_ij + 0.01)^2), "
               "w_ij the mean of the reference's other parts (no render it divides). Its 95 % "
               "interval is Monte Carlo noise only: the delete-one-part jackknife, Student's t "
               "at K - 1 degrees of freedom (how the true bias varies across the image is not "
               "uncertainty: the estimand is the mean over a fixed set of pixels). Being "
               "unbiased, an estimate of a bias near 0 can lie below 0. A pair "
               "<i>agrees</i> when two one-sided tests at 5 % put it within the margin "
               f"{EQUIVALENCE_MARGIN:g} (a tenth of the 1 % relMSE target), <i>differs</i> "
               "when a one-sided test puts it above, and is <i>undecided</i> otherwise. "
               "Times are render times with the one-off kernel compilation "
               "excluded (reported per setup at the end of each section). Time to 1%: for a "
               "sweep, the slowest step (never when any step's bias floor is above 1%); for a "
               "set of sampling strategies, the fastest one.</p></details>",
               self._toc(sections),
               "<details class='more' id='summary'><summary>Summary table (every comparison)"
               "</summary>" + self.table(["experiment", "pair", "bias (relMSE at convergence)",
                                          "time to 1% relMSE", "finding"], rows, "summary",
                                         left={0, 1, 4}) + "</details>"]
        out.extend(self.section(sec) for sec in sections)
        out.extend(f"<script src='{html.escape(s)}'></script>" for s in data_scripts)
        out.append(f"<script src='{COLORMAPS}'></script><script src='viewer.js'></script>")
        out.append("</body></html>")
        return "\n".join(out)

    @staticmethod
    def _toc(sections: list[dict]) -> str:
        items = ["<li><a href='#answers'>The answers</a></li>",
                 "<li><a href='#summary'>Summary table</a></li>"]
        for sec in sections:
            sub = "".join(f"<li><a href='#{anchor(sec['name'], g['name'])}'>"
                          f"{html.escape(g['title'])}</a></li>" for g in sec["groups"])
            items.append(f"<li><a href='#{anchor(sec['name'])}'>{html.escape(sec['title'])}"
                         "</a>" + (f"<ul>{sub}</ul>" if sub else "") + "</li>")
        return ("<nav><details class='more'><summary>Contents</summary><ul class='toc'>"
                + "".join(items) + "</ul></details></nav>")


def _sq(sq: dict) -> str:
    """A squared bias, its 95 % interval and its verdict."""
    return (f"{fmt_g(sq['value'])} [{fmt_g(sq['low'])}, {fmt_g(sq['high'])}] "
            f"{html.escape(sq['verdict'])}")


def _speed(p: dict) -> str:
    """Empirical / physical time at equal spp with its 95 % interval, or "tie"."""
    r = p["speed_ratio"]
    return f"{r['value']:.3f} [{r['low']:.3f}, {r['high']:.3f}] {html.escape(r['verdict'])}"


def _timing(c: dict) -> str:
    """How much work each pass timing covered (the row's timing resolution)."""
    t = c.get("timing") or {}
    if not t:
        return "-"
    note = "" if t["reached"] else " (below target: resolution)"
    return f"&ge; {fmt_t(t['min_timed_seconds'])} per timing{note}"
