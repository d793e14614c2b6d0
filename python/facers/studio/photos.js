// One photo of the Photos panel with the fit drawn over it (SVG, in the photo's pixels) and
// draggable keypoints. A drag is drawn here, in the browser; only the dropped point travels
// ("moved": view, name, col, row). The wheel zooms about the pointer, a drag on the photo
// pans it, a double click shows all of it again.
const COLORS = {
  lines: "#00dc00",
  landmarks: "#ff3030",
  silhouette: "#3fa9ff",
  outline: "#ffd400",
  keypoint: "#00e6ff",
  doubtful: "#ff00ff",
  user: "#ffffff",
};

function pointsAttr(points) {
  return points.map((p) => p[0].toFixed(1) + "," + p[1].toFixed(1)).join(" ");
}

export default {
  template: `
    <div class="facers-photo" :data-view="view" style="position:relative;width:100%">
      <svg ref="svg" :viewBox="box.x + ' ' + box.y + ' ' + box.w + ' ' + box.h" style="width:100%;display:block;touch-action:none;user-select:none"
           :style="{aspectRatio: width + ' / ' + height, cursor: panning ? 'grabbing' : 'default'}"
           @pointerdown="pan" @pointermove="move" @pointerup="drop" @pointercancel="drop"
           @wheel.prevent="zoom" @dblclick="reset">
        <image :href="src" x="0" y="0" :width="width" :height="height" />
        <g v-if="layers.silhouette" fill="none" :stroke="colors.silhouette" stroke-dasharray="6 4" vector-effect="non-scaling-stroke">
          <polyline v-for="(p, i) in shapes.silhouette || []" :key="'s' + i" :points="pts(p)" stroke-width="1.5" vector-effect="non-scaling-stroke" />
        </g>
        <g v-if="layers.outline" fill="none" :stroke="colors.outline">
          <polyline v-for="(p, i) in shapes.outline || []" :key="'o' + i" :points="pts(p)" stroke-width="1.5" vector-effect="non-scaling-stroke" />
        </g>
        <g v-if="layers.lines" fill="none" :stroke="colors.lines">
          <polyline v-for="(l, i) in shapes.lines || []" :key="'l' + i" :points="pts(l.points)" stroke-width="1.5" vector-effect="non-scaling-stroke" />
        </g>
        <g v-if="layers.landmarks" :fill="colors.landmarks">
          <circle v-for="(p, i) in shapes.landmarks || []" :key="'m' + i" :cx="p[0]" :cy="p[1]" :r="2.5 * unit" />
        </g>
        <g v-if="layers.keypoints">
          <g v-for="k in keypoints" :key="k.name" :transform="'translate(' + k.x + ',' + k.y + ')'"
             class="facers-keypoint" :data-name="k.name" :data-view="view"
             :style="{cursor: editable ? 'grab' : 'default'}" @pointerdown.stop="grab($event, k)">
            <circle :r="9 * unit" fill="rgba(0,0,0,0.01)" />
            <path :d="cross" fill="none" :stroke="kcolor(k)" :stroke-width="2 * unit" />
            <circle :r="6 * unit" fill="none" :stroke="kcolor(k)" :stroke-width="1.2 * unit" />
          </g>
        </g>
      </svg>
      <div style="position:absolute;left:6px;top:4px;color:#fff;font:12px sans-serif;text-shadow:0 0 3px #000;pointer-events:none">
        {{ title }}<span v-if="dragging"> — {{ dragging.name }} ({{ dragging.x.toFixed(0) }}, {{ dragging.y.toFixed(0) }})</span>
      </div>
    </div>`,
  props: {
    view: String,
    title: String,
    src: String,
    width: Number,
    height: Number,
    shapes: Object,
    layers: Object,
    editable: Boolean,
  },
  data() {
    return { dragging: null, panning: null, unit: 1, colors: COLORS, box: { x: 0, y: 0, w: 1, h: 1 } };
  },
  watch: {
    width() {
      this.reset();
    },
    height() {
      this.reset();
    },
  },
  computed: {
    keypoints() {
      const out = (this.shapes.keypoints || []).map((k) => ({ ...k }));
      if (this.dragging) {
        const k = out.find((p) => p.name === this.dragging.name);
        if (k) {
          k.x = this.dragging.x;
          k.y = this.dragging.y;
          k.source = "user";
        }
      }
      return out;
    },
    cross() {
      const r = 6 * this.unit;
      return `M ${-r} 0 L ${r} 0 M 0 ${-r} L 0 ${r}`;
    },
  },
  mounted() {
    // Marks are drawn a fixed number of screen pixels large whatever the photo's size.
    this.observer = new ResizeObserver(() => this.measure());
    this.observer.observe(this.$el);
    this.reset();
  },
  beforeUnmount() {
    this.observer?.disconnect();
  },
  methods: {
    pts: pointsAttr,
    measure() {
      const w = this.$el.clientWidth || this.width;
      this.unit = this.box.w / w;
    },
    reset() {
      this.box = { x: 0, y: 0, w: this.width, h: this.height };
      this.measure();
    },
    zoom(event) {
      // About the pointer: the photo pixel under it stays under it.
      const [px, py] = this.toImage(event, false);
      const f = Math.pow(1.2, event.deltaY / 100);
      const w = Math.min(this.width, Math.max(this.width / 16, this.box.w * f));
      const h = (w * this.height) / this.width;
      const x = px - ((px - this.box.x) * w) / this.box.w;
      const y = py - ((py - this.box.y) * h) / this.box.h;
      this.box = this.clamp({ x, y, w, h });
      this.measure();
    },
    clamp(b) {
      return {
        x: Math.min(this.width - b.w, Math.max(0, b.x)),
        y: Math.min(this.height - b.h, Math.max(0, b.y)),
        w: b.w,
        h: b.h,
      };
    },
    pan(event) {
      if (this.box.w >= this.width) return;
      this.$refs.svg.setPointerCapture(event.pointerId);
      this.panning = { x: event.clientX, y: event.clientY, box: { ...this.box } };
    },
    kcolor(k) {
      if (k.source === "user") return COLORS.user;
      if (k.doubtful) return COLORS.doubtful;
      return COLORS.keypoint;
    },
    toImage(event, clamp = true) {
      const svg = this.$refs.svg;
      const p = svg.createSVGPoint();
      p.x = event.clientX;
      p.y = event.clientY;
      const q = p.matrixTransform(svg.getScreenCTM().inverse());
      if (!clamp) return [q.x, q.y];
      return [Math.min(this.width - 1, Math.max(0, q.x)), Math.min(this.height - 1, Math.max(0, q.y))];
    },
    grab(event, k) {
      if (!this.editable) return;
      event.preventDefault();
      this.$refs.svg.setPointerCapture(event.pointerId);
      this.dragging = { name: k.name, x: k.x, y: k.y, moved: false };
    },
    move(event) {
      if (this.panning) {
        const s = this.box.w / (this.$el.clientWidth || this.width);
        const b = this.panning.box;
        this.box = this.clamp({
          x: b.x - (event.clientX - this.panning.x) * s,
          y: b.y - (event.clientY - this.panning.y) * s,
          w: b.w,
          h: b.h,
        });
        return;
      }
      if (!this.dragging) return;
      const [x, y] = this.toImage(event);
      this.dragging = { ...this.dragging, x, y, moved: true };
    },
    drop(event) {
      this.panning = null;
      if (!this.dragging) return;
      const d = this.dragging;
      this.dragging = null;
      if (d.moved) this.$emit("moved", { view: this.view, name: d.name, col: d.x, row: d.y });
    },
  },
};
