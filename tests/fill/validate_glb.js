// SPDX-License-Identifier: GPL-3.0-or-later
// Runs the Khronos glTF-Validator (npm gltf-validator) on every file named on the command line and
// prints one line per file: "<path> errors=<n> warnings=<n>" followed by the error messages.
// Exit status: 0 when every file has 0 errors, 1 otherwise, 77 when the validator is not installed
// (scripts/install-deps.sh --tests installs it).
'use strict';
const fs = require('fs');
const path = require('path');
const { execSync } = require('child_process');

function loadValidator() {
  const roots = [];
  try { roots.push(execSync('npm root -g', { encoding: 'utf8', stdio: ['ignore', 'pipe', 'ignore'] }).trim()); } catch (e) { /* no npm */ }
  roots.push('/usr/lib/node_modules', '/usr/local/lib/node_modules');
  for (const r of roots) {
    try { return require(path.join(r, 'gltf-validator')); } catch (e) { /* next */ }
  }
  return null;
}

(async () => {
  const validator = loadValidator();
  if (!validator) {
    console.log('SKIP: npm gltf-validator not installed (scripts/install-deps.sh --tests)');
    process.exit(77);
  }
  let failed = false;
  for (const file of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)));
    const issues = report.issues;
    console.log(`${file} errors=${issues.numErrors} warnings=${issues.numWarnings}`);
    for (const m of issues.messages) {
      if (m.severity === 0) console.log(`  ${m.code} ${m.pointer || ''} ${m.message}`);
    }
    if (issues.numErrors > 0) failed = true;
  }
  process.exit(failed ? 1 : 0);
})().catch((e) => { console.log(`validator crashed: ${e}`); process.exit(1); });
