// Load one .glb with three.js's GLTFLoader under Node.js and print a JSON summary of the scene.
//
//   node tests/tools/three_load.mjs FILE.glb
//
// three is resolved from env THREE_DIR, else <repo>/.tools/node (npm install --prefix .tools/node three).
// Prints {"objects": [{"name", "type", "instanced", "count", "vertices"}], "extensions": [...]}; a
// loader error goes to stderr with exit status 1.
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import path from "node:path";
import { pathToFileURL, fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const prefix = process.env.THREE_DIR || path.join(here, "..", "..", ".tools", "node");
const require = createRequire(path.join(prefix, "package.json"));
let three, loaderModule;
try {
  three = await import(pathToFileURL(require.resolve("three")).href);
  loaderModule = await import(pathToFileURL(require.resolve("three/examples/jsm/loaders/GLTFLoader.js")).href);
} catch (err) {
  console.error(`cannot load three from ${prefix}: ${err.message}`);
  process.exit(3);
}
const data = readFileSync(process.argv[2]);
const buffer = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
new loaderModule.GLTFLoader().parse(buffer, "", (gltf) => {
  const objects = [];
  gltf.scene.traverse((o) => {
    objects.push({
      name: o.name, type: o.type, instanced: !!o.isInstancedMesh, count: o.isInstancedMesh ? o.count : null,
      vertices: o.geometry ? o.geometry.attributes.position.count : null,
      first: o.isInstancedMesh ? (() => { const m = new three.Matrix4(); o.getMatrixAt(0, m);
        const p = new three.Vector3().setFromMatrixPosition(m); return [p.x, p.y, p.z]; })() : null,
    });
  });
  console.log(JSON.stringify({ objects, extensions: gltf.parser.json.extensionsUsed || [] }));
}, (err) => { console.error(String(err && err.stack || err)); process.exit(1); });
