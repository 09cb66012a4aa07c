// A small three.js viewer: a renderer in a container, a scene with light and a ground grid,
// OrbitControls, and rendering on demand (when something changed), not in a loop.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

export class Viewer {
  constructor(container, camera) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setClearColor(0x15171a);
    container.prepend(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(3, 6, 4);
    this.scene.add(sun);
    const grid = new THREE.GridHelper(10, 20, 0x555a62, 0x33373e);
    this.scene.add(grid);
    this.camera = camera;
    this.controls = new OrbitControls(camera, this.renderer.domElement);
    this.controls.addEventListener('change', () => this.render());
    this.pending = false;
    this.onResize = [];
    new ResizeObserver(() => this.resize()).observe(container);
  }

  get width() { return this.container.clientWidth; }
  get height() { return this.container.clientHeight; }

  resize() {
    const w = this.width, h = this.height;
    if (!w || !h) return;
    this.renderer.setSize(w, h, false);
    const c = this.camera;
    if (c.isPerspectiveCamera) c.aspect = w / h;
    else { const a = w / h; c.left = -c.top * a; c.right = c.top * a; }
    c.updateProjectionMatrix();
    for (const f of this.onResize) f(w, h);
    this.render();
  }

  render() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.renderer.render(this.scene, this.camera);
      for (const f of this.afterRender || []) f();
    });
  }
}

export function note(container, text) {
  let n = container.querySelector('.note');
  if (!n) { n = document.createElement('div'); n.className = 'note'; container.append(n); }
  n.textContent = text;
  n.hidden = !text;
}
