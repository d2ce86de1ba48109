// Runs the Khronos glTF-Validator (npm gltf-validator) on each .glb named on the command line
// and prints one JSON line per file: {file, errors, warnings, infos, hints, issues}. Exits
// with 1 when any file has an error or cannot be read.
//   node tests/js/validate-gltf.mjs out/default/sim/flexion/motion.glb ...
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

let failed = false;
for (const file of process.argv.slice(2)) {
  try {
    const bytes = new Uint8Array(await readFile(file));
    const report = await validator.validateBytes(bytes, { uri: file, maxIssues: 0 });
    const issues = report.issues;
    console.log(
      JSON.stringify({
        file,
        errors: issues.numErrors,
        warnings: issues.numWarnings,
        infos: issues.numInfos,
        hints: issues.numHints,
        issues: issues.messages.map((m) => `${m.severity} ${m.code} ${m.pointer ?? ""}: ${m.message}`),
        info: report.info,
      }),
    );
    if (issues.numErrors > 0) failed = true;
  } catch (e) {
    console.log(JSON.stringify({ file, errors: 1, issues: [`cannot validate: ${e}`] }));
    failed = true;
  }
}
process.exit(failed ? 1 : 0);
