// The fields table (frontend/fields.json) as a module: which fused field is drawn where, with
// its label, unit, colour and axis rules. Plain data, so the recording page, the live page and
// later printed reports draw a field the same way; the backend can read the same JSON.

import table from "../fields.json" with { type: "json" };

/**
 * @typedef {object} Field
 * @property {string} label
 * @property {string} unit       the unit as fusion/columns.py names it ("deg", "m/s", "m")
 * @property {string} [symbol]   how the unit is written after a value ("°"), else `unit`
 * @property {string} [color]
 * @property {number} digits
 * @property {number} [wrap]     a circular quantity: it wraps at this value (heading, 360)
 * @property {"dots"} [draw]     drawn as points, never as a line across the wrap
 * @property {string} [measured_if] the recording's flag without which this field is not
 *                               drawn ("measures_airspeed": airspeed needs a pitot)
 *
 * @typedef {object} Panel
 * @property {string} id         the element id on the page ("fig6")
 * @property {string} key        the chart's name in code and tests ("speed")
 * @property {string} [figure]   the paper's figure number, where it is one
 * @property {string} title
 * @property {string} axis       the y axis label, with its unit
 * @property {string[]} fields
 * @property {{fixed?: number[], ticks?: number[], min_span?: number}} y
 * @property {string[]} [unmeasured] fields left out because the board does not measure them
 *
 * @typedef {object} TraceSpec
 * @property {string} id
 * @property {string} figure
 * @property {string} title
 * @property {string} x
 * @property {string} y
 * @property {string[]} fields
 */

/** @type {Record<string, Field>} */
export const FIELDS = /** @type {Record<string, Field>} */ (/** @type {unknown} */ (table.fields));
/** @type {Panel[]} */
export const PANELS = /** @type {Panel[]} */ (table.panels);
/** @type {TraceSpec} */
export const TRACE = table.trace;
/** The charts the recording page's field picker adds: every stored series not in PANELS or TRACE.
 * @type {Panel[]} */
export const FIELD_CHARTS = /** @type {Panel[]} */ (table.field_charts);

/** A picker chart by its key ("acc"), or undefined. @param {string} key */
export const fieldChart = (key) => FIELD_CHARTS.find((p) => p.key === key);

/** A field's entry; an unknown name is a programming error, said at once. */
export function field(name) {
  const f = FIELDS[name];
  if (!f) throw new Error(`${name} is not in frontend/fields.json`);
  return f;
}

/** "12.3 °", "4.0 m/s": a value the way its field is written. */
export function formatValue(name, v) {
  const f = field(name);
  if (v == null || !Number.isFinite(v)) return "–";
  return `${v.toFixed(f.digits)} ${f.symbol ?? f.unit}`;
}

/** A panel's title as shown: "Fig 6 · Speed", or just "Heading". */
export function panelTitle(p) {
  return p.figure ? `${p.figure} · ${p.title}` : p.title;
}

/** Every field the time charts and the trace need, for one series request. */
export const SHOWN_FIELDS = [...new Set([...TRACE.fields, ...PANELS.flatMap((p) => p.fields)])];

/**
 * The panels as a recording's board measures them: a field with `measured_if` is left out
 * (and listed in the panel's `unmeasured`) where that flag of `flags` is false, so a board
 * without a pitot shows no airspeed rather than its pressure noise.
 * @param {Record<string, any>} flags a recording (its `measures_airspeed`, ...)
 * @returns {Panel[]}
 */
export function panelsFor(flags) {
  const measured = (/** @type {string} */ name) => {
    const f = field(name);
    return !f.measured_if || Boolean(flags[f.measured_if]);
  };
  return PANELS.map((p) => ({ ...p, fields: p.fields.filter(measured), unmeasured: p.fields.filter((n) => !measured(n)) }));
}
