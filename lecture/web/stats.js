// stats.js: owns window.__pbrStats, the page's own measurements that tests and `make bench` read
// (latencies from input to paint, first frames, phases of a frame, plot paints, errors).
export const stats = (window.__pbrStats = { latencies: [], firstFrame: {}, frames: 0, errors: [] });
stats.timeline = { script: performance.now() };

// a bounded push: the arrays are read by tests, not kept forever
export function record(name, value, cap = 5000) {
  const a = (stats[name] = stats[name] || []);
  if (a.length < cap) a.push(value);
}
