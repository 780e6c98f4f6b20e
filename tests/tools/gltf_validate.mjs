// Runs the Khronos glTF-Validator on one GLB and prints its issue counts and messages as JSON.
// Usage: node gltf_validate.mjs NODE_MODULES_DIR FILE.glb
import { readFileSync } from 'fs';
import { createRequire } from 'module';
import path from 'path';

const require = createRequire(path.join(process.argv[2], 'noop.js'));
const validator = require('gltf-validator');
const bytes = new Uint8Array(readFileSync(process.argv[3]));
const report = await validator.validateBytes(bytes, { maxIssues: 1000 });
console.log(JSON.stringify({
  errors: report.issues.numErrors,
  warnings: report.issues.numWarnings,
  messages: report.issues.messages.map((m) => `${m.severity} ${m.code} ${m.pointer ?? ''}: ${m.message}`),
}));
