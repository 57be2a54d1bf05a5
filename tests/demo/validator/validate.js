// node validate.js FILE… — runs Khronos' glTF-Validator (the gltf-validator package, installed
// here by scripts/setup's npm step) on each file and prints one line per file with its error,
// warning, info and hint counts, then every error and warning. Exits 0 when no file has an error
// or a warning (infos and hints are fine), 1 when one has, 2 on a usage or read error, and 77
// (ctest's SKIP_RETURN_CODE) when the package is not installed.
'use strict';

const fs = require('fs');
const path = require('path');

let validator;
try {
  validator = require(path.join(__dirname, 'node_modules', 'gltf-validator'));
} catch (error) {
  console.log(`SKIPPED: gltf-validator is not installed in ${__dirname}/node_modules ` +
              '(scripts/setup installs it with npm ci)');
  process.exit(77);
}

async function validate(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  // The files under test embed their buffers, so an external resource is itself a defect.
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) => Promise.reject(new Error(`unexpected external uri ${uri}`)),
  });
  const issues = report.issues;
  console.log(`${file}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, ` +
              `${issues.numInfos} infos, ${issues.numHints} hints (gltf-validator ` +
              `${report.validatorVersion})`);
  for (const message of issues.messages) {
    if (message.severity <= 1) {
      const kind = message.severity === 0 ? 'error' : 'warning';
      console.log(`  ${kind} ${message.code} at ${message.pointer || message.offset}: ` +
                  message.message);
    }
  }
  return issues.numErrors === 0 && issues.numWarnings === 0;
}

async function main() {
  const files = process.argv.slice(2);
  if (files.length === 0) {
    console.error('usage: node validate.js FILE…');
    return 2;
  }
  let clean = true;
  for (const file of files) {
    try {
      clean = (await validate(file)) && clean;
    } catch (error) {
      console.error(`${file}: ${error.message || error}`);
      return 2;
    }
  }
  return clean ? 0 : 1;
}

main().then((code) => process.exit(code));
