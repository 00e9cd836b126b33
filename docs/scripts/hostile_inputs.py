#!/usr/bin/env python3
"""Writes the hostile inputs of docs/benchmarks.md ("Hostile inputs") into a folder:
each is a small file that once crashed, hung or exhausted raymap, or read outside its
folder. Usage: hostile_inputs.py OUT_DIR (run from the repository's root)."""
import json, base64, struct, zlib, copy, os, sys
out = sys.argv[1] if len(sys.argv) > 1 else 'hostile'
os.makedirs(out, exist_ok=True)
src_scene = os.path.abspath('scenes/cornell-box.gltf')
os.chdir(out)
src = json.load(open(src_scene))
def save(name, doc): json.dump(doc, open(name,'w'))
# 1. a node scaled by 3e38
d = copy.deepcopy(src); d['nodes'][0]['scale'] = [3e38]*3; save('scale.gltf', d)
# minimal triangle doc
pos = struct.pack('<9f', 0,0,0, 1,0,0, 0,1,0)
def tri_doc(extra_bin=b''):
    b = pos + extra_bin
    return {"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
      "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
      "buffers":[{"byteLength":len(b),"uri":"data:application/octet-stream;base64,"+base64.b64encode(b).decode()}],
      "bufferViews":[{"buffer":0,"byteLength":36}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}]}
# 2. 30 primitives sharing one bufferless sparse accessor of 2^24 elements
d = tri_doc(bytes([1,0,0,0]) + struct.pack('<3f',1,0,0))
d['bufferViews'] += [{"buffer":0,"byteOffset":36,"byteLength":1},{"buffer":0,"byteOffset":40,"byteLength":12}]
d['accessors'].append({"componentType":5126,"count":1<<24,"type":"VEC3","min":[0,0,0],"max":[1,0,0],
   "sparse":{"count":1,"indices":{"bufferView":1,"componentType":5121},"values":{"bufferView":2}}})
d['meshes'][0]['primitives'] = [{"attributes":{"POSITION":1}}]*30
save('sparse.gltf', d)
# 3. three PNG bombs of 13000^2 grey texels (real zlib data)
w = h = 13000
raw_row = b'\x00' + b'\x00'*w
comp = zlib.compressobj(9)
data = b''.join(comp.compress(raw_row) for _ in range(h)) + comp.flush()
def chunk(t, b): return struct.pack('>I', len(b)) + t + b + struct.pack('>I', zlib.crc32(t+b) & 0xffffffff)
png = b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 0, 0, 0, 0)) + chunk(b'IDAT', data) + chunk(b'IEND', b'')
open('bomb.png','wb').write(png)
d = tri_doc(); uv = struct.pack('<6f',0,0,1,0,0,1)
b = pos + uv
d['buffers'][0] = {"byteLength":len(b),"uri":"data:application/octet-stream;base64,"+base64.b64encode(b).decode()}
d['bufferViews'].append({"buffer":0,"byteOffset":36,"byteLength":24})
d['accessors'].append({"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"})
d['meshes'][0]['primitives'][0]['attributes']['TEXCOORD_0'] = 1
d['meshes'][0]['primitives'][0]['material'] = 0
d['materials'] = [{"pbrMetallicRoughness":{"baseColorTexture":{"index":i}}} for i in range(3)]
d['textures'] = [{"source":i} for i in range(3)]
d['images'] = [{"uri":"bomb.png"},{"uri":"./bomb.png"},{"uri":"sub/../bomb.png"}]
d['meshes'][0]['primitives'] = [dict(d['meshes'][0]['primitives'][0], material=i) for i in range(3)]
save('bombs.gltf', d)
# 4. Cornell box with one wall scaled 1000x and a block raised
d = copy.deepcopy(src)
for n in d['nodes']:
    if n.get('name') == 'back_wall': n['scale'] = [1000,1000,1000]
    if n.get('name') == 'short_block': t = n.get('translation',[0,0,0]); n['translation'] = [t[0], t[1]+0.05, t[2]]
save('bigwall.gltf', d)
# 5. 100,001 identical instances, and 100,001 distinct ones, of the Cornell box's short block
for kind in ['same','distinct']:
    d = copy.deepcopy(src)
    block = next(n for n in d['nodes'] if n.get('name') == 'short_block')
    start = len(d['nodes'])
    for i in range(100001):
        n = {"mesh": block['mesh']}
        for k in ('translation','rotation','scale'):
            if k in block: n[k] = block[k]
        if kind == 'distinct':
            t = list(n.get('translation',[0,0,0])); t[0] += (i % 317) * 0.01; t[2] += (i // 317) * 0.01; n['translation'] = t
        d['nodes'].append(n)
    d['scenes'][0]['nodes'] += list(range(start, start+100001))
    save(f'instances-{kind}.gltf', d)
# 6. a mesh of 64,000 repeated triangles
b = pos * 64000
d = tri_doc()
d['buffers'][0] = {"byteLength":len(b),"uri":"data:application/octet-stream;base64,"+base64.b64encode(b).decode()}
d['bufferViews'][0]['byteLength'] = len(b)
d['accessors'][0]['count'] = 192000
d['scenes'][0]['nodes'].append(1); d['nodes'].append({"name":"lamp","extensions":{"KHR_lights_punctual":{"light":0}},"translation":[0.2,0.2,1]})
d['extensionsUsed'] = ["KHR_lights_punctual"]; d['extensions'] = {"KHR_lights_punctual":{"lights":[{"type":"point","intensity":10}]}}
save('repeated.gltf', d)
# 7. buffers naming a FIFO and /dev/zero; 8. reads outside the folder
os.makedirs('scene', exist_ok=True)
if not os.path.exists('scene/fifo.bin'): os.mkfifo('scene/fifo.bin')
open('secret.bin','wb').write(pos)
for name, uri in [('fifo','fifo.bin'),('zero','/dev/zero'),('dotdot','../secret.bin'),('pct','%2e%2e/secret.bin'),('abs',os.path.abspath('secret.bin')),('passwd','/etc/passwd'),('proc','/proc/self/status')]:
    d = tri_doc(); d['buffers'][0] = {"byteLength":36,"uri":uri}; save(f'scene/{name}.gltf', d)
# 9. a 942-byte-class node graph where nodes have several parents (2^21 expansions)
d = tri_doc(); nodes = []
L = 21
for l in range(L):
    for _ in range(2):
        n = {"mesh":0}
        if l+1 < L: n["children"] = [2*(l+1), 2*(l+1)+1]
        nodes.append(n)
d['nodes'] = nodes; d['scenes'][0]['nodes'] = [0,1]; save('dag.gltf', d)
print('wrote the hostile inputs to', os.getcwd())
