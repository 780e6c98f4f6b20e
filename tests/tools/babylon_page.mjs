// Runs inside headless Chromium (see babylon_chromium.mjs): Babylon.js on a WebGL canvas loads
// the GLB named in the page's `?glb=` query over HTTP with range requests, the way MSFT_lod is
// meant to stream: the loader fetches the coarsest level's bytes first and each finer level
// only once the previous one is shown. Every level is recorded when Babylon announces it
// loaded (MSFT_lod's onNodeLODsLoadedObservable), from the meshes it has enabled at that moment:
// the previous level is disposed before the new one is enabled, so they are that level's.
// The outcome is left in `window.meshlodResult`.

// Only the modules used (all of @babylonjs/core is 3,400 files, which take Chromium half a
// minute to fetch); the glTF loader brings its materials and extensions, MSFT_lod among them.
import { Engine } from '@babylonjs/core/Engines/engine.js';
import { Color4 } from '@babylonjs/core/Maths/math.color.js';
import { AppendSceneAsync, SceneLoader } from '@babylonjs/core/Loading/sceneLoader.js';
import { Scene } from '@babylonjs/core/scene.js';
import '@babylonjs/core/Helpers/sceneHelpers.js';
import '@babylonjs/loaders/glTF/2.0/index.js';
import '@babylonjs/loaders/glTF/glTFFileLoader.js';

SceneLoader.ShowLoadingScreen = false;  // its overlay would cover the screenshot
const glb = new URLSearchParams(location.search).get('glb');
const canvas = document.getElementById('view');
const engine = new Engine(canvas, true, { preserveDrawingBuffer: true });
const scene = new Scene(engine);
const background = [51, 77, 102];  // a colour no lit, textured surface is likely to match
scene.clearColor = new Color4(background[0] / 255, background[1] / 255, background[2] / 255, 1);

// The enabled meshes with geometry: what the engine would draw now.
const shownMeshes = () => scene.meshes.filter((m) => m.isEnabled() && m.getTotalVertices() > 0).map((m) => ({
  name: m.name,
  triangles: m.getTotalIndices() / 3,
  // Babylon's PBR material holds glTF's normalTexture as bumpTexture, baseColorTexture as albedoTexture.
  normal_texture: Boolean(m.material && m.material.bumpTexture),
  base_color_texture: Boolean(m.material && m.material.albedoTexture),
}));

// Pixels of the rendered frame that differ from the background: the object is on screen.
function coveredFraction() {
  const copy = document.createElement('canvas');
  copy.width = canvas.width;
  copy.height = canvas.height;
  const context = copy.getContext('2d');
  context.drawImage(canvas, 0, 0);
  const pixels = context.getImageData(0, 0, copy.width, copy.height).data;
  let covered = 0;
  for (let i = 0; i < pixels.length; i += 4)
    if (Math.abs(pixels[i] - background[0]) + Math.abs(pixels[i + 1] - background[1]) + Math.abs(pixels[i + 2] - background[2]) > 12)
      ++covered;
  return covered / (copy.width * copy.height);
}

const loads = [];  // in loading order: index 0 is the coarsest level
let usesMsftLod = false;
// AppendSceneAsync resolves once the coarsest level is shown; the finer ones stream on after
// it. The final frame is taken when the loader reports every level complete.
let complete = null;
SceneLoader.OnPluginActivatedObservable.add((plugin) => {
  complete = new Promise((resolve) => plugin.onCompleteObservable.addOnce(() => resolve()));
  plugin.onExtensionLoadedObservable.add((extension) => {
    if (extension.name !== 'MSFT_lod') return;
    usesMsftLod = true;
    extension.onNodeLODsLoadedObservable.add((index) => loads.push({ index, meshes: shownMeshes() }));
  });
});

try {
  await AppendSceneAsync(glb, scene, { pluginOptions: { gltf: { useRangeRequests: true } } });
  await complete;
  await scene.whenReadyAsync();
  scene.createDefaultCamera(true, true, true);
  scene.activeCamera.alpha += Math.PI;  // the default camera looks at glTF's back (-Z): face the front
  scene.createDefaultLight(true);
  await scene.whenReadyAsync();
  scene.render();
  const info = engine.getGlInfo();
  window.meshlodResult = {
    renderer: `${info.vendor} / ${info.renderer} / ${info.version}`,
    uses_msft_lod: usesMsftLod,
    loads,
    final: shownMeshes(),
    covered_fraction: coveredFraction(),
  };
} catch (error) {
  window.meshlodResult = { error: String(error && error.message ? error.message : error) };
}
