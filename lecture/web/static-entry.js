// static-entry.js: the entry of the static copy's bundle (lecture/static.py bundles it into one
// classic script with esbuild: chromium loads no module scripts from file://). The precomputed
// source goes in first, so main.js finds window.__pbrTransport.
import "./static-source.js";
import "./main.js";
