// The page's two DOM helpers, shared by its modules.

/** The first element matching `sel` below `root`. */
export const $ = (sel, root = document) => root.querySelector(sel);

/** An element: `attrs` set as attributes (`class` and `text` as such; true: present; false,
 * null, undefined: left out), then the children that are not null, undefined or false. */
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") e.className = v;
    else if (k === "text") e.textContent = v;
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children) if (c !== null && c !== undefined && c !== false) e.append(c);
  return e;
}
