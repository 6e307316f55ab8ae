// Type-check and run a Foxglove/Lichtblick layout's user script on decoded bag messages.
//
//   node user_script.mjs LAYOUT.json SCRIPT_ID MESSAGES.json
//
// MESSAGES.json is decode.mjs's output. The script's source is compiled with the TypeScript
// compiler in strict mode against a declaration of the app's "./types" module (Input<T>: the
// event the app passes: topic, receiveTime, message), then transpiled to CommonJS and called
// on every message of its `inputs`, in log-time order, as the app does. Output (stdout, JSON):
//   {"inputs": [...], "output": topic, "diagnostics": [...], "results": [{"log_time", "value"}]}
import { readFileSync } from 'node:fs';

import ts from 'typescript';

const TYPES = `
export type Time = { sec: number; nsec: number };
export type Input<T extends string> = { topic: T; receiveTime: Time; message: any };
`;

function typeCheck(source) {
  const files = new Map([['/script/index.ts', source], ['/script/types.ts', TYPES]]);
  const options = { strict: true, noEmit: true, target: ts.ScriptTarget.ES2020,
                    module: ts.ModuleKind.CommonJS, types: [], lib: ['lib.es2020.d.ts'] };
  const host = ts.createCompilerHost(options);
  const read = host.readFile.bind(host);
  const exists = host.fileExists.bind(host);
  host.readFile = (f) => files.get(f) ?? read(f);
  host.fileExists = (f) => files.has(f) || exists(f);
  const dirExists = host.directoryExists?.bind(host);
  host.directoryExists = (d) => d === '/script' || (dirExists ? dirExists(d) : false);
  host.getSourceFile = (f, lang) => {
    const text = host.readFile(f);
    return text === undefined ? undefined : ts.createSourceFile(f, text, lang, true);
  };
  const program = ts.createProgram(['/script/index.ts'], options, host);
  return ts.getPreEmitDiagnostics(program).map((d) => ts.flattenDiagnosticMessageText(
    d.messageText, '\n'));
}

function load(source) {
  const js = ts.transpileModule(source, {
    compilerOptions: { module: ts.ModuleKind.CommonJS, target: ts.ScriptTarget.ES2020 },
  }).outputText;
  const module = { exports: {} };
  const requireStub = (name) => {
    throw new Error(`the user script requires ${name} at run time`);
  };
  new Function('module', 'exports', 'require', js)(module, module.exports, requireStub);
  return module.exports;
}

const [layoutPath, scriptId, messagesPath] = process.argv.slice(2);
const layout = JSON.parse(readFileSync(layoutPath, 'utf8'));
const node = layout.userNodes?.[scriptId];
if (!node) throw new Error(`${layoutPath}: no user script ${scriptId}`);
const diagnostics = typeCheck(node.sourceCode);
const script = load(node.sourceCode);
const decoded = JSON.parse(readFileSync(messagesPath, 'utf8'));
const events = decoded.messages
  .filter((m) => script.inputs.includes(m.topic))
  .sort((a, b) => (BigInt(a.log_time) < BigInt(b.log_time) ? -1 :
    BigInt(a.log_time) > BigInt(b.log_time) ? 1 : 0));
const results = [];
for (const m of events) {
  const t = BigInt(m.log_time);
  const receiveTime = { sec: Number(t / 1000000000n), nsec: Number(t % 1000000000n) };
  const value = script.default({ topic: m.topic, receiveTime, message: m.message });
  if (value !== undefined) results.push({ log_time: m.log_time, value });
}
process.stdout.write(JSON.stringify({ inputs: script.inputs, output: script.output, diagnostics,
                                      results }));
