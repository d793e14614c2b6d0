// The studio's 3D view: a facers .glb (18 muscle morph targets and a jaw joint) in three.js.
//
// three.js is NiceGUI's own bundle (r187, "nicegui-scene" in the page's import map), so the
// page loads no other copy. The view draws only when something changed (a pose, a camera move,
// a loaded face): an idle view costs no frames. Shading follows facers.render: ambient 0.3 and a
// Lambert light of 0.75 from the viewer's upper left, on the texture's values as stored (no
// colour-space conversion), both sides of every triangle lit.
//
// Cameras are facers cameras (facers.Camera: q = R·p + t, pixel centres at integers): the
// server sends R, t, focal and principal point and the view sets the three.js camera so that a
// vertex lands on the same pixel as in facers.render.
//
// A face pair (the morph panel) is one .glb on face A's mesh with A's muscle targets, B's
// muscle targets (suffix "@b") and the shape target "shape_b" (B − A); face B's texture and
// texture coordinates come by URL and are blended in the fragment shader: eq. 9 evaluated at
// the rendered pixels, colour = (1 − t)·A(uv_A) + t·B(uv_B).
import { THREE, GLTFLoader, OrbitControls } from "nicegui-scene";

const loader = new GLTFLoader();
const X_AXIS = new THREE.Vector3(1, 0, 0);

window.facersStudio = window.facersStudio || { views: {} };

function smoothstep(x) {
  return x * x * (3 - 2 * x);
}

export default {
  template: `
    <div class="facers-view" :style="{position: 'relative', width: width + 'px', height: height + 'px'}">
      <canvas :width="width" :height="height" :style="{width: width + 'px', height: height + 'px', display: 'block'}"></canvas>
      <div class="facers-view-status" style="position:absolute;left:8px;bottom:6px;color:#ccc;font:12px sans-serif;pointer-events:none"></div>
    </div>`,
  props: {
    name: String,
    width: Number,
    height: Number,
    background: Array,
  },

  mounted() {
    THREE.ColorManagement.enabled = false;
    this.canvas = this.$el.querySelector("canvas");
    this.status = this.$el.querySelector(".facers-view-status");
    this.frames = 0;
    this.lastFrameMs = null;
    this.shownMs = null;
    this.poseSeq = 0;
    this.drawnSeq = 0;
    this.weights = [];
    this.jawDeg = 0;
    this.t = 0;
    this.spec = null;
    this.mesh = null;
    this.overlays = { wireframe: false, lines: false };
    this.linesDirty = true;
    try {
      // ?antialias=0 in the page's URL turns multisampling off (4 samples cost software GL,
      // SwiftShader, about as much as the rest of a frame; benches/bench_studio.py measures both).
      const antialias = new URLSearchParams(window.location.search).get("antialias") !== "0";
      this.renderer = new THREE.WebGLRenderer({
        canvas: this.canvas,
        antialias,
        preserveDrawingBuffer: true,
      });
    } catch (error) {
      this.status.textContent = "WebGL is not available in this browser: " + error;
      this.renderer = null;
      return;
    }
    this.renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
    this.renderer.setPixelRatio(1);
    this.renderer.setSize(this.width, this.height, false);
    const bg = this.background || [24, 24, 28];
    this.renderer.setClearColor(new THREE.Color(bg[0] / 255, bg[1] / 255, bg[2] / 255), 1);

    this.scene = new THREE.Scene();
    this.scene.add(new THREE.AmbientLight(0xffffff, 0.3 * Math.PI));
    this.camera = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.01, 100);
    this.light = new THREE.DirectionalLight(0xffffff, 0.75 * Math.PI);
    this.lightTarget = new THREE.Object3D();
    // facers' default light comes from (-0.4, -0.5, -1) in its camera frame (x right, y down,
    // z forward); three.js cameras have y up and look along -z.
    this.light.position.set(-0.4, 0.5, 1);
    this.light.target = this.lightTarget;
    this.camera.add(this.light);
    this.camera.add(this.lightTarget);
    this.scene.add(this.camera);
    this.makeControls();
    this.blend = { value: 0 };
    this.lineMaterial = new THREE.LineBasicMaterial({ color: 0x00dc00 });
    this.wireMaterial = new THREE.MeshBasicMaterial({
      color: 0x101010,
      wireframe: true,
      transparent: true,
      opacity: 0.12,
    });
    window.facersStudio.views[this.name] = this;
  },

  beforeUnmount() {
    if (window.facersStudio.views[this.name] === this) delete window.facersStudio.views[this.name];
    this.controls?.dispose();
    this.renderer?.dispose();
  },

  methods: {
    makeControls() {
      this.controls?.dispose();
      this.camera.up.set(0, 1, 0);
      this.controls = new OrbitControls(this.camera, this.canvas);
      this.controls.enableDamping = false; // damping would need frames after the pointer stops
      this.controls.addEventListener("change", () => this.requestRender());
    },

    requestRender() {
      if (this.pending || !this.renderer) return;
      this.pending = true;
      requestAnimationFrame(() => {
        this.pending = false;
        this.renderNow();
      });
    },

    renderNow() {
      if (this.overlays.lines && this.linesDirty) this.updateLines();
      this.renderer.render(this.scene, this.camera);
      this.frames += 1;
      this.lastFrameMs = performance.now();
      this.drawnSeq = this.poseSeq;
      // The next animation frame comes once the browser has shown this one.
      const frame = this.frames;
      requestAnimationFrame(() => {
        if (this.frames === frame) this.shownMs = performance.now();
      });
    },

    // --- loading -------------------------------------------------------------------------
    async load(spec) {
      if (!this.renderer) return false;
      const gltf = await loader.loadAsync(spec.url);
      let mesh = null;
      gltf.scene.traverse((o) => {
        if (o.isMesh && !mesh) mesh = o;
      });
      if (!mesh) throw new Error("the .glb has no mesh");
      const map = mesh.material.map || null;
      if (map) {
        map.colorSpace = THREE.NoColorSpace; // shade the stored values, as facers.render does
        map.needsUpdate = true;
      }
      const material = new THREE.MeshLambertMaterial({
        map,
        color: map ? 0xffffff : mesh.material.color,
        side: THREE.DoubleSide,
        polygonOffset: true, // the feature lines are drawn just in front of the skin
        polygonOffsetFactor: 1,
        polygonOffsetUnits: 1,
      });
      if (spec.pair && spec.pair.texture) await this.addSecondTexture(mesh, material, spec.pair);
      if (spec.fade) this.fadeNeck(material, spec.fade);
      mesh.material = material;
      mesh.frustumCulled = false; // morph targets move vertices outside the neutral bounds

      if (this.root) {
        this.scene.remove(this.root);
        this.root.traverse((o) => o.geometry?.dispose?.());
      }
      this.root = gltf.scene;
      this.mesh = mesh;
      this.positionsUrl = null;
      this.spec = spec;
      this.targetIndex = spec.muscles.map((n) => mesh.morphTargetDictionary[n]);
      this.targetIndexB = spec.pair
        ? spec.muscles.map((n) => mesh.morphTargetDictionary[n + spec.pair.suffix])
        : null;
      this.shapeIndex = spec.pair ? mesh.morphTargetDictionary[spec.pair.shape_target] : null;
      this.jaw = mesh.skeleton ? mesh.skeleton.bones.find((b) => b.name === "jaw") : null;
      this.jawIndex = mesh.skeleton ? mesh.skeleton.bones.indexOf(this.jaw) : -1;
      if (this.weights.length !== spec.muscles.length) this.weights = spec.muscles.map(() => 0);
      if (!spec.pair) this.t = 0;
      this.blend.value = this.t;

      this.wire = mesh.isSkinnedMesh
        ? new THREE.SkinnedMesh(mesh.geometry, this.wireMaterial)
        : new THREE.Mesh(mesh.geometry, this.wireMaterial);
      if (mesh.isSkinnedMesh) this.wire.bind(mesh.skeleton, mesh.bindMatrix);
      this.wire.morphTargetInfluences = mesh.morphTargetInfluences; // the same array: same pose
      this.wire.frustumCulled = false;
      this.wire.visible = this.overlays.wireframe;
      mesh.parent.add(this.wire);
      this.buildLines(spec.lines || {});
      this.scene.add(this.root);
      this.applyPose();
      if (spec.camera) this.setCamera(spec.camera);
      this.status.textContent = "";
      this.renderNow();
      return true;
    },

    async set_positions(url) {
      // A re-fitted mesh before its texture: new base positions and normals (float32, the
      // .glb's vertex order) for the loaded face; its texture, morph targets and pose stay.
      const mesh = this.mesh;
      if (!mesh) return false;
      const response = await fetch(url);
      if (!response.ok) throw new Error("re-fitted mesh: HTTP " + response.status);
      const data = new Float32Array(await response.arrayBuffer());
      if (this.mesh !== mesh) return false; // another face was loaded meanwhile
      const geometry = mesh.geometry;
      const count = geometry.attributes.position.count;
      if (data.length !== 6 * count) {
        throw new Error(`re-fitted mesh: ${data.length / 6} vertices for ${count}`);
      }
      geometry.attributes.position.array.set(data.subarray(0, 3 * count));
      geometry.attributes.position.needsUpdate = true;
      if (geometry.attributes.normal) {
        geometry.attributes.normal.array.set(data.subarray(3 * count));
        geometry.attributes.normal.needsUpdate = true;
      }
      geometry.computeBoundingSphere();
      this.positionsUrl = url;
      this.positionsLoaded = (this.positionsLoaded || 0) + 1;
      this.linesDirty = true;
      this.renderNow();
      const loaded = this.positionsLoaded;
      requestAnimationFrame(() => {
        if (this.positionsLoaded === loaded) this.positionsShownMs = performance.now();
      });
      return true;
    },

    async addSecondTexture(mesh, material, pair) {
      const [texture, uvData] = await Promise.all([
        new THREE.TextureLoader().loadAsync(pair.texture),
        fetch(pair.uv).then((r) => {
          if (!r.ok) throw new Error("texture coordinates of face B: HTTP " + r.status);
          return r.arrayBuffer();
        }),
      ]);
      const uv = new Float32Array(uvData);
      const count = mesh.geometry.attributes.position.count;
      if (uv.length !== 2 * count) {
        throw new Error(`face B has ${uv.length / 2} texture coordinates for ${count} vertices`);
      }
      texture.flipY = false; // glTF's convention: v grows downwards
      texture.colorSpace = THREE.NoColorSpace;
      texture.needsUpdate = true;
      mesh.geometry.setAttribute("uvB", new THREE.BufferAttribute(uv, 2));
      const blend = this.blend;
      material.customProgramCacheKey = () => "facers-eq9";
      material.onBeforeCompile = (shader) => {
        shader.uniforms.mapB = { value: texture };
        shader.uniforms.blendT = blend;
        shader.vertexShader = shader.vertexShader
          .replace("#include <uv_pars_vertex>", "#include <uv_pars_vertex>\nattribute vec2 uvB;\nvarying vec2 vUvB;")
          .replace("#include <uv_vertex>", "#include <uv_vertex>\nvUvB = uvB;");
        shader.fragmentShader = shader.fragmentShader
          .replace(
            "#include <map_pars_fragment>",
            "#include <map_pars_fragment>\nuniform sampler2D mapB;\nuniform float blendT;\nvarying vec2 vUvB;",
          )
          .replace(
            "#include <map_fragment>",
            "diffuseColor *= mix(texture2D(map, vMapUv), texture2D(mapB, vUvB), blendT);",
          );
      };
    },

    // The neck fades into the background below its fade heights [top A, bottom A, top B,
    // bottom B] (mixed by the morph's t), as facers.render draws it: no disc from below.
    fadeNeck(material, fade) {
      const before = material.onBeforeCompile;
      const blend = this.blend;
      const bg = (this.background || [24, 24, 28]).map((c) => c / 255);
      const key = material.customProgramCacheKey ? material.customProgramCacheKey() : "";
      material.customProgramCacheKey = () => key + "facers-fade";
      material.onBeforeCompile = (shader, renderer) => {
        before.call(material, shader, renderer);
        shader.uniforms.fadeHeights = { value: new THREE.Vector4(...fade) };
        shader.uniforms.fadeBackground = { value: new THREE.Vector3(...bg) };
        shader.uniforms.fadeT = blend;
        shader.vertexShader = shader.vertexShader
          .replace("#include <common>", "#include <common>\nvarying float vFadeY;")
          .replace("#include <skinning_vertex>", "#include <skinning_vertex>\nvFadeY = transformed.y;");
        shader.fragmentShader = shader.fragmentShader
          .replace(
            "#include <common>",
            "#include <common>\nvarying float vFadeY;\nuniform vec4 fadeHeights;\nuniform vec3 fadeBackground;\nuniform float fadeT;",
          )
          .replace(
            "#include <dithering_fragment>",
            "#include <dithering_fragment>\n{ vec2 h = mix(fadeHeights.xy, fadeHeights.zw, fadeT);" +
              " float s = smoothstep(h.y, h.x, vFadeY); gl_FragColor.rgb = mix(fadeBackground, gl_FragColor.rgb, s); }",
          );
      };
    },

    buildLines(lines) {
      if (this.lines) {
        this.scene.remove(this.lines);
        this.lines.geometry.dispose();
      }
      // One segment list over all feature lines; positions follow the pose (updateLines).
      const pairs = [];
      for (const entry of Object.values(lines)) {
        const ids = entry.ids;
        for (let i = 0; i + 1 < ids.length; i++) pairs.push(ids[i], ids[i + 1]);
        if (entry.closed && ids.length > 2) pairs.push(ids[ids.length - 1], ids[0]);
      }
      this.lineIds = pairs;
      const geometry = new THREE.BufferGeometry();
      geometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * pairs.length), 3));
      this.lines = new THREE.LineSegments(geometry, this.lineMaterial);
      this.lines.frustumCulled = false;
      this.lines.visible = this.overlays.lines;
      this.scene.add(this.lines);
      this.linesDirty = true;
    },

    updateLines() {
      // The skinned, morphed positions of the lines' vertices, as the GPU computes them.
      this.root.updateMatrixWorld(true);
      this.mesh.skeleton?.update();
      const out = this.lines.geometry.attributes.position;
      const p = new THREE.Vector3();
      for (let i = 0; i < this.lineIds.length; i++) {
        this.mesh.getVertexPosition(this.lineIds[i], p);
        p.applyMatrix4(this.mesh.matrixWorld);
        out.setXYZ(i, p.x, p.y, p.z);
      }
      out.needsUpdate = true;
      this.linesDirty = false;
    },

    // --- pose ----------------------------------------------------------------------------
    applyPose() {
      if (!this.mesh) return;
      const inf = this.mesh.morphTargetInfluences;
      const t = this.spec.pair ? this.t : 0;
      for (let m = 0; m < this.weights.length; m++) {
        if (this.targetIndexB) {
          inf[this.targetIndex[m]] = (1 - t) * this.weights[m];
          inf[this.targetIndexB[m]] = t * this.weights[m];
        } else {
          inf[this.targetIndex[m]] = this.weights[m];
        }
      }
      if (this.shapeIndex !== null && this.shapeIndex !== undefined) inf[this.shapeIndex] = t;
      this.blend.value = t;
      if (this.jaw) {
        if (this.spec.pair) {
          // The jaw pivot moves with the morph: joint at the pivot, inverse bind matrix -pivot.
          const a = this.spec.pair.jaw_pivot_a;
          const b = this.spec.pair.jaw_pivot_b;
          const pivot = new THREE.Vector3(
            (1 - t) * a[0] + t * b[0],
            (1 - t) * a[1] + t * b[1],
            (1 - t) * a[2] + t * b[2],
          );
          this.jaw.position.copy(pivot);
          this.mesh.skeleton.boneInverses[this.jawIndex].makeTranslation(-pivot.x, -pivot.y, -pivot.z);
        }
        this.jaw.quaternion.setFromAxisAngle(X_AXIS, THREE.MathUtils.degToRad(this.jawDeg));
      }
      this.linesDirty = true;
      this.requestRender();
    },

    set_pose(weights, jawDeg, seq) {
      this.stopAnimation();
      this.weights = weights.slice();
      this.jawDeg = jawDeg;
      if (seq !== undefined && seq !== null) this.poseSeq = seq;
      this.applyPose();
    },

    set_t(t, seq) {
      this.t = t;
      if (seq !== undefined && seq !== null) this.poseSeq = seq;
      this.applyPose();
    },

    stopAnimation() {
      if (this.animation) {
        cancelAnimationFrame(this.animation.frame);
        this.animation.resolve(false);
        this.animation = null;
      }
    },

    animate_to(weights, jawDeg, seconds, seq) {
      // A short ease-in/ease-out (smoothstep) from the current pose; resolves when done.
      this.stopAnimation();
      const from = this.weights.slice();
      const jaw0 = this.jawDeg;
      const start = performance.now();
      return new Promise((resolve) => {
        const step = () => {
          const x = Math.min(1, (performance.now() - start) / (1000 * seconds));
          const s = smoothstep(x);
          this.weights = from.map((w, m) => w + s * (weights[m] - w));
          this.jawDeg = jaw0 + s * (jawDeg - jaw0);
          if (x >= 1) {
            this.weights = weights.slice();
            this.jawDeg = jawDeg;
            if (seq !== undefined && seq !== null) this.poseSeq = seq;
            this.animation = null;
            this.applyPose();
            resolve(true);
            return;
          }
          this.applyPose();
          this.animation.frame = requestAnimationFrame(step);
        };
        this.animation = { frame: requestAnimationFrame(step), resolve };
      });
    },

    // --- camera --------------------------------------------------------------------------
    setCamera(cam) {
      // facers.Camera → three.js: camera axes x = R[0], y = -R[1], z = -R[2]; position -Rᵀt.
      const R = cam.rotation;
      const t = cam.translation;
      const x = new THREE.Vector3(...R[0]);
      const y = new THREE.Vector3(...R[1]).negate();
      const z = new THREE.Vector3(...R[2]).negate();
      const position = new THREE.Vector3(
        -(R[0][0] * t[0] + R[1][0] * t[1] + R[2][0] * t[2]),
        -(R[0][1] * t[0] + R[1][1] * t[1] + R[2][1] * t[2]),
        -(R[0][2] * t[0] + R[1][2] * t[1] + R[2][2] * t[2]),
      );
      const f = cam.focal;
      const [cx, cy] = cam.principal;
      const W = this.width;
      const H = this.height;
      const depth = Math.hypot(t[0], t[1], t[2]);
      const near = cam.projection === "perspective" ? cam.near : Math.max(1e-3, 0.01 * depth);
      const far = 4 * depth + 10;
      let camera;
      if (cam.projection === "perspective") {
        camera = new THREE.PerspectiveCamera(30, W / H, near, far);
        camera.updateProjectionMatrix = function () {
          // The pinhole of facers.render: col = f·x/z + cx, row = f·y/z + cy (y down).
          const a = (2 * (cx + 0.5)) / W - 1;
          const b = 1 - (2 * (cy + 0.5)) / H;
          const n = this.near;
          const fr = this.far;
          this.projectionMatrix.set(
            (2 * f) / W, 0, -a, 0,
            0, (2 * f) / H, -b, 0,
            0, 0, -(fr + n) / (fr - n), (-2 * fr * n) / (fr - n),
            0, 0, -1, 0,
          );
          this.projectionMatrixInverse.copy(this.projectionMatrix).invert();
        };
      } else {
        camera = new THREE.OrthographicCamera(
          -(cx + 0.5) / f,
          (W - cx - 0.5) / f,
          (cy + 0.5) / f,
          -(H - cy - 0.5) / f,
          near,
          far,
        );
      }
      camera.position.copy(position);
      camera.quaternion.setFromRotationMatrix(new THREE.Matrix4().makeBasis(x, y, z));
      camera.updateProjectionMatrix();
      camera.add(this.light);
      camera.add(this.lightTarget);
      this.scene.remove(this.camera);
      this.camera = camera;
      this.scene.add(camera);
      this.camSpec = cam;
      this.makeControls();
      if (cam.target) this.controls.target.set(...cam.target);
      this.requestRender();
    },

    set_camera(cam) {
      this.setCamera(cam);
    },

    get_camera() {
      // The current three.js camera as a facers.Camera (after orbiting and zooming).
      const c = this.camera;
      c.updateMatrixWorld(true);
      const e = c.matrixWorld.elements; // column-major: columns are the camera's axes
      const ax = [e[0], e[1], e[2]];
      const ay = [e[4], e[5], e[6]];
      const az = [e[8], e[9], e[10]];
      const R = [ax, ay.map((v) => -v), az.map((v) => -v)];
      const p = [e[12], e[13], e[14]];
      const tr = R.map((row) => -(row[0] * p[0] + row[1] * p[1] + row[2] * p[2]));
      const W = this.width;
      const H = this.height;
      if (c.isOrthographicCamera) {
        const cxw = (c.right + c.left) / 2;
        const cyw = (c.top + c.bottom) / 2;
        const dx = (c.right - c.left) / (2 * c.zoom);
        const dy = (c.top - c.bottom) / (2 * c.zoom);
        const left = cxw - dx;
        const top = cyw + dy;
        const f = W / (2 * dx);
        return {
          rotation: R, translation: tr, focal: f, principal: [-left * f - 0.5, top * f - 0.5],
          width: W, height: H, projection: "orthographic", near: this.camSpec?.near ?? 0.001,
          focal_y: H / (2 * dy),
        };
      }
      return { ...this.camSpec, rotation: R, translation: tr };
    },

    set_overlays(overlays) {
      this.overlays = { ...this.overlays, ...overlays };
      if (this.wire) this.wire.visible = this.overlays.wireframe;
      if (this.lines) this.lines.visible = this.overlays.lines;
      this.linesDirty = true;
      this.requestRender();
    },

    // What the tests and benchmarks read (window.facersStudio.views[name].state()).
    state() {
      const influences = {};
      if (this.mesh) {
        for (const [name, i] of Object.entries(this.mesh.morphTargetDictionary)) {
          influences[name] = this.mesh.morphTargetInfluences[i];
        }
      }
      return {
        url: this.spec?.url ?? null,
        positions_url: this.positionsUrl ?? null,
        positions_loaded: this.positionsLoaded || 0,
        positions_shown_ms: this.positionsShownMs ?? null,
        influences,
        jaw_deg: this.jawDeg,
        t: this.t,
        frames: this.frames,
        last_frame_ms: this.lastFrameMs,
        shown_ms: this.shownMs ?? null,
        pose_seq: this.poseSeq,
        drawn_seq: this.drawnSeq,
        overlays: this.overlays,
        animating: !!this.animation,
      };
    },
  },
};
