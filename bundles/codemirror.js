// bundles/codemirror.js: the parts of CodeMirror 6 the exercise's editor uses (lecture/web/demo/exercise.js),
// bundled with esbuild into one ES module at set-up (`make setup`: node_modules/.bundles/codemirror/codemirror.js),
// served as /vendor/codemirror/codemirror.js and loaded by the exercise when it first opens.
export { basicSetup, EditorView } from "codemirror";
export { indentWithTab } from "@codemirror/commands";
export { cpp } from "@codemirror/lang-cpp";
export { indentUnit } from "@codemirror/language";
export { lintGutter, setDiagnostics } from "@codemirror/lint";
export { Compartment, EditorState, Prec } from "@codemirror/state";
export { oneDark } from "@codemirror/theme-one-dark";
export { keymap } from "@codemirror/view";
