// Marker colours by side (the character's left / right) and error colours for the review.
export function markerColor(name) {
  if (name.startsWith('l_')) return '#4fa3ff';
  if (name.startsWith('r_')) return '#ff8a3d';
  return '#3ccf72';
}

// Reprojection error (pixels) → colour: green under 1 px, amber under 4 px, red above.
export const ERROR_STEPS = [[1, '#3ccf72'], [4, '#f0b429'], [Infinity, '#ff5c5c']];
export function errorColor(px) {
  if (px === null || px === undefined) return '#9aa0a8';
  for (const [limit, c] of ERROR_STEPS) if (px < limit) return c;
  return '#ff5c5c';
}
