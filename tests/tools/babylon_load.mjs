// Loads a GLB in Babylon.js (its NullEngine: the whole engine and glTF loader, no GPU) and
// prints as JSON what the loader made of it: the MSFT_lod levels it loaded, in order, and the
// meshes left in the scene. Babylon loads MSFT_lod progressively, coarsest level first, each
// finer one replacing the last, so a complete load ends with LOD0 alone.
// Usage: node babylon_load.mjs NODE_MODULES_DIR FILE.glb
import { readFileSync } from 'fs';
import path from 'path';
import { pathToFileURL } from 'url';

const modules = process.argv[2];
const load = (p) => import(pathToFileURL(path.join(modules, p)).href);
const BABYLON = await load('@babylonjs/core/index.js');
await load('@babylonjs/loaders/glTF/index.js');

const engine = new BABYLON.NullEngine();
const scene = new BABYLON.Scene(engine);
const lodsLoaded = [];
let usesMsftLod = false;
BABYLON.SceneLoader.OnPluginActivatedObservable.add((plugin) => {
  plugin.onExtensionLoadedObservable.add((extension) => {
    if (extension.name !== 'MSFT_lod') return;
    usesMsftLod = true;
    extension.onNodeLODsLoadedObservable.add((index) => lodsLoaded.push(index));
  });
});
const bytes = new Uint8Array(readFileSync(process.argv[3]));
await BABYLON.SceneLoader.AppendAsync('', bytes, scene, undefined, '.glb');
await scene.whenReadyAsync();
console.log(JSON.stringify({
  uses_msft_lod: usesMsftLod,
  lods_loaded: lodsLoaded,
  meshes: scene.meshes.filter((m) => m.getTotalVertices() > 0).map((m) => ({
    name: m.name,
    triangles: m.getTotalIndices() / 3,
    textures: m.material ? m.material.getActiveTextures().length : 0,
  })),
}));
engine.dispose();
