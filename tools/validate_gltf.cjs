// Validates glTF files with the Khronos glTF Validator (npm package gltf-validator) and exits
// non-zero when any file has errors or warnings. Usage: node tools/validate_gltf.cjs FILE...
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

async function main() {
  let bad = 0;
  for (const file of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      uri: path.basename(file),
      maxIssues: 50,
    });
    const { numErrors, numWarnings, numInfos } = report.issues;
    console.log(`${file}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos`);
    for (const m of report.issues.messages) {
      if (m.severity <= 1) console.log(`  ${m.code} at ${m.pointer}: ${m.message}`);
    }
    if (numErrors > 0 || numWarnings > 0) bad += 1;
  }
  process.exit(bad ? 1 : 0);
}
main().catch((e) => {
  console.error(e);
  process.exit(2);
});
