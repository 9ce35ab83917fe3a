"""References a case file can name: theory its probes are compared with.

A case file's ``[reference]`` table names one of :data:`REFERENCES` by ``type`` and gives its
parameters; the reference reads the run's probe files and returns validation rows
(:meth:`sphsim.case.Case.validate`), and names the runs ``make validate`` makes
(``validations``, from the table's ``runs``: row name → ``--set`` overrides).

``wave_maker`` — Biesel's linear theory of the piston wave-maker (Biesel & Suquet 1951;
    Dean & Dalrymple 1991, §6.2): a paddle of stroke S (peak to peak) at period T in depth d
    makes waves of height H with H/S = 2 (cosh 2kd − 1) / (sinh 2kd + 2kd), k from the
    linear dispersion relation ω² = g k tanh kd. The height is measured at the named gauges
    in the window after the wave train's ramped front has passed (front at the group
    velocity c_g = ½ (ω/k)(1 + 2kd / sinh 2kd), plus ``settle`` periods) and before the
    reflection from the flume's far end (length ``length``) comes back: the mean over whole
    periods of the crest-to-trough height; the period from the mean spacing of up-crossings.
``natural_frequency`` — the lowest sloshing mode of a rectangular tank of length L and depth
    d, ω1² = g (π/L) tanh(π d / L) (Lamb 1932, §227; Faltinsen & Timokha 2009): measured
    from the free oscillation of the elevation at the named gauge after ``after`` seconds
    (the forcing over), by the mean spacing of zero crossings about the mean.
``convergence`` — no theory: the peak of a probe's series (averaged over a sensor
    integration time ``window``), compared between the runs of increasing resolution
    ``runs``; the two finest must agree within ``tolerance``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .config import ConfigError

__all__ = ["REFERENCES", "get_reference", "biesel_height_ratio", "wavenumber",
           "sloshing_frequency", "crossing_period"]


def wavenumber(omega: float, depth: float, g: float) -> float:
    """k solving ω² = g k tanh(k d) (Newton from the deep-water guess)."""
    k = omega * omega / g
    for _ in range(100):
        f = g * k * math.tanh(k * depth) - omega * omega
        df = g * math.tanh(k * depth) + g * k * depth / math.cosh(k * depth) ** 2
        step = f / df
        k -= step
        if abs(step) < 1e-15 * k:
            break
    return k


def biesel_height_ratio(kd: float) -> float:
    """H/S of a piston wave-maker: 2 (cosh 2kd − 1) / (sinh 2kd + 2kd)."""
    return 2.0 * (math.cosh(2 * kd) - 1.0) / (math.sinh(2 * kd) + 2 * kd)


def sloshing_frequency(length: float, depth: float, g: float) -> float:
    """ω1 = √(g (π/L) tanh(π d / L)), the lowest sloshing mode."""
    k = math.pi / length
    return math.sqrt(g * k * math.tanh(k * depth))


def crossing_period(t: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray]:
    """The mean period of ``y(t)`` about its mean, from its up-crossings (linearly
    interpolated); returns (period, crossing times). NaN with fewer than two crossings."""
    if y.size < 3:
        return math.nan, np.empty(0)
    z = y - y.mean()
    i = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
    tc = t[i] - z[i] * (t[i + 1] - t[i]) / (z[i + 1] - z[i])
    if tc.size < 2:
        return math.nan, tc
    return float((tc[-1] - tc[0]) / (tc.size - 1)), tc


def _probe(result_dir, name):
    from .probes import read_probe
    path = Path(result_dir) / "probes" / f"{name}.csv"
    if not path.exists():
        raise ConfigError(f"the run in '{result_dir}' has no probe '{name}'")
    cols, data = read_probe(path)
    return cols, data


def _finished(result_dir) -> bool:
    """Whether the run in ``result_dir`` reached its end (its result is marked complete)."""
    from .io import OutputError, open_result
    try:
        return bool(open_result(result_dir).complete)
    except (OutputError, OSError):   # (no readable result: not a finished run)
        return False


def _num(ref, key, where, positive=True):
    v = ref.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (positive and not v > 0):
        raise ConfigError(f"reference '{where}' needs '{key}', a positive number")
    return float(v)


class Reference:
    """A comparison of a run's probes with theory (see the module docstring)."""

    name = "base"
    keys: tuple = ()

    def __init__(self, table: dict, dim: int):
        unknown = set(table) - set(self.keys) - {"type", "runs"}
        if unknown:
            raise ConfigError(f"reference '{self.name}' has no key '{sorted(unknown)[0]}' "
                              f"(keys: {', '.join(self.keys + ('runs',))})")
        self.t = table
        self.dim = dim
        runs = table.get("runs", {})
        if not isinstance(runs, dict) or not all(isinstance(v, dict) for v in runs.values()):
            raise ConfigError("reference 'runs' must be a table of tables: row name → "
                              "{section.key = value}")
        self.runs = runs

    def validations(self, case) -> dict:
        return {name: dict(over) for name, over in self.runs.items()}

    def compare(self, case, result_dir, *, stream=None) -> list[dict]:
        raise NotImplementedError


class WaveMaker(Reference):
    name = "wave_maker"
    keys = ("gauges", "depth", "stroke", "period", "length", "settle", "g")

    def compare(self, case, result_dir, *, stream=None):
        d = _num(self.t, "depth", self.name)
        S = _num(self.t, "stroke", self.name)
        T = _num(self.t, "period", self.name)
        Lf = _num(self.t, "length", self.name)
        g = float(self.t.get("g", 9.81))
        settle = float(self.t.get("settle", 2.0))
        w = 2 * math.pi / T
        k = wavenumber(w, d, g)
        cg = 0.5 * w / k * (1 + 2 * k * d / math.sinh(2 * k * d))
        ratio = biesel_height_ratio(k * d)
        rows = []
        for gname, xg in self.t.get("gauges", {}).items():
            cols, data = _probe(result_dir, gname)
            t, eta = data[:, 1], data[:, 2]
            t0 = xg / cg + settle * T
            t1 = (2 * Lf - xg) / cg
            sel = (t >= t0) & (t <= min(t1, t[-1]))
            nper = int((min(t1, t[-1]) - t0) // T)
            if nper < 1:
                rows.append(self._row(gname, xg, math.nan, math.nan, ratio, k * d, T,
                                      f"window [{t0:.3g}, {t1:.3g}] s holds no whole period"))
                continue
            Hs = []
            for j in range(nper):
                m = (t >= t0 + j * T) & (t < t0 + (j + 1) * T)
                Hs.append(eta[m].max() - eta[m].min())
            H = float(np.mean(Hs))
            Tm, _ = crossing_period(t[sel], eta[sel])
            rows.append(self._row(gname, xg, H / S, Tm, ratio, k * d, T,
                                  f"t = {t0:.3g}–{t0 + nper * T:.3g} s, {nper} periods"))
        if stream is not None:
            for r in rows:
                print(f"  {r['validation']}: {r['value']} ({r['target']})", file=stream)
        return rows

    @staticmethod
    def _row(gname, xg, hs, Tm, ratio, kd, T, window):
        err_h = hs / ratio - 1 if math.isfinite(hs) else math.nan    # signed: low < 0
        err_t = Tm / T - 1 if math.isfinite(Tm) else math.nan
        ok = bool(abs(err_h) <= 0.05 and abs(err_t) <= 0.01)
        return {"validation": f"wave flume gauge {gname} (x = {xg:g} m) vs Biesel's theory",
                "metric": "H/S against 2(cosh 2kd − 1)/(sinh 2kd + 2kd); period against T",
                "value": f"H/S {hs:.4f} vs {ratio:.4f} ({err_h:+.1%}); T {Tm:.4f} s vs "
                         f"{T:g} s ({err_t:+.2%})",
                "target": "H/S within 5 %, T within 1 %", "pass": ok,
                "resolution": f"kd = {kd:.3f}, {window}"}


class NaturalFrequency(Reference):
    name = "natural_frequency"
    keys = ("gauge", "length", "depth", "after", "g")

    def compare(self, case, result_dir, *, stream=None):
        L = _num(self.t, "length", self.name)
        d = _num(self.t, "depth", self.name)
        after = float(self.t.get("after", 0.0))
        g = float(self.t.get("g", 9.81))
        gname = str(self.t.get("gauge", ""))
        cols, data = _probe(result_dir, gname)
        t, eta = data[:, 1], data[:, 2]
        sel = t >= after
        Tm, tc = crossing_period(t[sel], eta[sel])
        w1 = sloshing_frequency(L, d, g)
        T1 = 2 * math.pi / w1
        err = Tm / T1 - 1 if math.isfinite(Tm) else math.nan
        row = {"validation": f"sloshing tank L = {L:g} m, d = {d:g} m: lowest natural "
                             "frequency vs linear theory",
               "metric": "free-oscillation period (zero crossings of the wall gauge) vs "
                         "2π/ω1, ω1² = g (π/L) tanh(π d/L)",
               "value": f"{Tm:.4f} s vs {T1:.4f} s ({err:+.2%}), {max(tc.size - 1, 0)} "
                        "periods",
               "target": "within 2 %", "pass": bool(abs(err) <= 0.02),
               "resolution": f"free decay from t = {after:g} s"}
        if stream is not None:
            print(f"  {row['validation']}: {row['value']}", file=stream)
        return [row]


class Convergence(Reference):
    name = "convergence"
    keys = ("probe", "column", "window", "tolerance")

    def peak(self, result_dir) -> float:
        cols, data = _probe(result_dir, str(self.t.get("probe", "")))
        col = str(self.t.get("column", cols[2]))
        if col not in cols:
            raise ConfigError(f"probe '{self.t.get('probe')}' has no column '{col}'")
        t, y = data[:, 1], data[:, cols.index(col)]
        win = float(self.t.get("window", 0.0))
        if win > 0 and t.size > 1:
            avg = np.array([y[(t >= ti - 0.5 * win) & (t <= ti + 0.5 * win)].mean()
                            for ti in t])
        else:
            avg = y
        finite = avg[np.isfinite(avg)]
        return float(finite.max()) if finite.size else math.nan

    def compare(self, case, result_dir, *, stream=None):
        result_dir = Path(result_dir)
        mine = self.peak(result_dir)
        tol = float(self.t.get("tolerance", 0.1))
        names = list(self.runs)
        rows = [{"validation": f"{case.name}: peak {self.t.get('probe')} "
                               f"{self.t.get('column', '')}".rstrip(),
                 "metric": f"maximum of the probe averaged over {self.t.get('window', 0)} s",
                 "value": f"{mine:.5g}", "target": "—", "pass": True,
                 "resolution": result_dir.name}]
        peaks, unfinished = {}, []
        for n in names:
            sib = result_dir.parent / n
            if (sib / "probes").exists():
                peaks[n] = self.peak(sib)
                if not _finished(sib):
                    unfinished.append(n)
        if len(peaks) >= 2 and result_dir.name == names[-1] and names[-2] in peaks:
            a, b = peaks[names[-2]], peaks[names[-1]]
            rel = abs(b - a) / abs(b)
            value = ", ".join(f"{n} {peaks[n]:.5g}" for n in names if n in peaks)
            value += f"; change {rel:.1%}"
            if unfinished:   # a peak of a run cut short is not a result
                value += f" (not at their end: {', '.join(unfinished)})"
            rows.append({"validation": f"{case.name}: impact-pressure convergence",
                         "metric": "relative change of the peak between the two finest "
                                   "resolutions",
                         "value": value, "target": f"≤ {tol:.0%}",
                         "pass": bool(rel <= tol) and not unfinished,
                         "resolution": " → ".join(n for n in names if n in peaks)})
        if stream is not None:
            for r in rows:
                print(f"  {r['validation']}: {r['value']}", file=stream)
        return rows


REFERENCES = {c.name: c for c in (WaveMaker, NaturalFrequency, Convergence)}


def get_reference(table: dict, dim: int) -> Reference:
    """The reference a case file's ``[reference]`` table names."""
    kind = table.get("type")
    if kind not in REFERENCES:
        raise ConfigError(f"unknown reference type {kind!r} (known: {', '.join(REFERENCES)})")
    return REFERENCES[kind](table, dim)
