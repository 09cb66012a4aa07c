// Validate a .glb / .gltf with the Khronos glTF validator (npm package gltf-validator).
// Usage: node tests/gltf_validate.mjs FILE
// Prints one JSON object on stdout: {validatorVersion, numErrors, numWarnings, numInfos, numHints,
// messages: [{code, severity, pointer, message}], truncated}. Exit 0 when the report was produced
// (whatever it says), 2 on bad usage or when the validator could not read the file, 3 when the
// gltf-validator package is not installed.
import { readFile } from "node:fs/promises";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);

const file = process.argv[2];
if (!file) {
  console.error("usage: node gltf_validate.mjs FILE");
  process.exit(2);
}

let validator;
try {
  validator = require("gltf-validator");
} catch (err) {
  console.error(`gltf-validator is not installed (run npm ci in the repository root): ${err.message}`);
  process.exit(3);
}

try {
  const bytes = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(bytes, { uri: file, maxIssues: 100 });
  const issues = report.issues;
  console.log(
    JSON.stringify({
      validatorVersion: report.validatorVersion,
      numErrors: issues.numErrors,
      numWarnings: issues.numWarnings,
      numInfos: issues.numInfos,
      numHints: issues.numHints,
      truncated: issues.truncated,
      messages: issues.messages.map(({ code, severity, pointer, message }) => ({ code, severity, pointer, message })),
    }),
  );
} catch (err) {
  console.error(`gltf-validator failed on ${file}: ${err}`);
  process.exit(2);
}
