// Numbers as people read them: four significant digits, exponents only when they help.

/** 34.83416 -> "34.83", 4166666.7 -> "4.167e6", 0.000176 -> "1.762e-4", null -> "—". */
export function fmt(x, digits = 4) {
  if (x === null || x === undefined) return "—";
  if (typeof x !== "number") return String(x);
  if (!Number.isFinite(x)) return String(x);
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a >= 1e5 || a < 1e-3) {
    const [m, e] = x.toExponential(digits - 1).split("e");
    return `${String(Number(m))}e${Number(e)}`;
  }
  return String(Number(x.toPrecision(digits)));
}

/** A duration in seconds, short. */
export function seconds(s) {
  if (s === null || s === undefined) return "—";
  return s < 10 ? `${s.toFixed(1)} s` : `${Math.round(s)} s`;
}
