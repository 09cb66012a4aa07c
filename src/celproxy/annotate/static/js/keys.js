// The keyboard map: one table, used by the handler and shown on the page (Keys ?).
export const KEYS = [
  ['→ or D', 'next frame', 'nextFrame'],
  ['← or A', 'previous frame', 'prevFrame'],
  ['Tab or N', 'next marker (limb in boxes mode)', 'nextMarker'],
  ['Shift+Tab', 'previous marker', 'prevMarker'],
  ['X', 'current marker not visible in this frame', 'hide'],
  ['Delete', 'clear the current marker (not annotated) / delete the selected box', 'clear'],
  ['C', 'copy the previous frame\'s markers into this frame', 'copyPrev'],
  ['I', 'interpolate markers between annotated frames (in the range shown)', 'interpolate'],
  ['G', 'suggest every missing marker from the fully annotated frames (prior + tracking)', 'suggest'],
  ['Enter', 'accept this frame\'s suggested markers', 'acceptFrame'],
  ['L', 'go to the suggested marker the propagation is least sure of', 'leastSure'],
  ['Ctrl+Z', 'undo', 'undo'],
  ['Ctrl+Shift+Z or Ctrl+Y', 'redo', 'redo'],
  ['M / B', 'edit markers / limb boxes', 'toggleMode'],
  ['S', 'scan this frame for limb boxes', 'scan'],
  ['R', 'show / hide the solve overlay', 'overlay'],
  ['F', 'zoom to fit (mouse wheel zooms)', 'fit'],
  ['?', 'this help', 'help'],
];

export function actionFor(e) {
  const k = e.key, ctrl = e.ctrlKey || e.metaKey;
  if (ctrl && (k === 'z' || k === 'Z')) return e.shiftKey ? 'redo' : 'undo';
  if (ctrl && (k === 'y' || k === 'Y')) return 'redo';
  if (ctrl || e.altKey) return null;
  switch (k) {
    case 'ArrowRight': case 'd': case 'D': return 'nextFrame';
    case 'ArrowLeft': case 'a': case 'A': return 'prevFrame';
    case 'Tab': return e.shiftKey ? 'prevMarker' : 'nextMarker';
    case 'n': case 'N': return 'nextMarker';
    case 'x': case 'X': return 'hide';
    case 'Delete': case 'Backspace': return 'clear';
    case 'c': case 'C': return 'copyPrev';
    case 'i': case 'I': return 'interpolate';
    case 'g': case 'G': return 'suggest';
    case 'Enter': return 'acceptFrame';
    case 'l': case 'L': return 'leastSure';
    case 'm': case 'M': return 'markersMode';
    case 'b': case 'B': return 'boxesMode';
    case 's': case 'S': return 'scan';
    case 'r': case 'R': return 'overlay';
    case 'f': case 'F': return 'fit';
    case '?': return 'help';
    default: return null;
  }
}

export function renderKeys(table) {
  table.replaceChildren(...KEYS.map(([keys, what]) => {
    const tr = document.createElement('tr');
    tr.innerHTML = '<td><kbd></kbd></td><td></td>';
    tr.querySelector('kbd').textContent = keys;
    tr.lastChild.textContent = what;
    return tr;
  }));
}
