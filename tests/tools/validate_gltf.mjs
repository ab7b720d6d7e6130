#!/usr/bin/env node
// Run the Khronos glTF-Validator (npm `gltf-validator`) on one .glb/.gltf and print its report as JSON.
//
// Usage: node validate_gltf.mjs FILE
// The validator is loaded from $GLTF_VALIDATOR_DIR, else from <repo>/.tools/node
// (install: npm install --prefix .tools/node gltf-validator@2.0.0-dev.3.10).
// Exit codes: 0 report printed (the caller judges it), 1 the validator rejected the file,
// 3 the validator is not installed, 2 usage error.
import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';

const repo = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');
const nodeDir = process.env.GLTF_VALIDATOR_DIR || path.join(repo, '.tools', 'node');
let validator;
try {
  validator = createRequire(path.join(nodeDir, 'package.json'))('gltf-validator');
} catch (e) {
  console.error(`cannot load gltf-validator from ${nodeDir}: ${e.message}`);
  process.exit(3);
}
const file = process.argv[2];
if (!file) { console.error('usage: node validate_gltf.mjs FILE.glb|FILE.gltf'); process.exit(2); }
const full = path.resolve(file);
const options = {
  uri: path.basename(full),
  format: full.toLowerCase().endsWith('.glb') ? 'glb' : 'gltf',
  maxIssues: 0,
  writeTimestamp: false,
  // side files (.bin, textures) are read relative to the .gltf, as an importer would
  externalResourceFunction: (uri) => new Promise((resolve, reject) => {
    fs.readFile(path.resolve(path.dirname(full), decodeURIComponent(uri)),
      (err, data) => (err ? reject(err.toString()) : resolve(new Uint8Array(data))));
  }),
};
try {
  const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(full)), options);
  console.log(JSON.stringify(report));
} catch (e) {
  console.error(`validator rejected ${file}: ${e}`);
  process.exit(1);
}
