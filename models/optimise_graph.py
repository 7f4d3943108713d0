"""Rewrite an exported network into an equivalent graph that onnxruntime runs faster on the CPU.

    python models/optimise_graph.py MODEL.onnx [OUTPUT.onnx]    (default: MODEL.onnx in place)

The U-Net is left as it is; what changes is the full-resolution one-channel tail of the broad
U-Net (`SlopeShading` with detail_mix and broad, training/model.py): the output is
mix + blur(shading - mix), cropped to the tile's centre. As exported, the 49-tap Gaussian (sigma 8)
runs over the whole tile, and onnxruntime's blocked layout computes each one-channel convolution
for 8 channels. Rewritten, the blur is computed only for the crop (from the cells it reads,
which lie inside the tile, so the zero padding never mattered), with the columns folded into 8
channels (polyphase): the horizontal pass becomes an 8 -> 8 channel convolution of 7 taps and
the vertical one a depthwise convolution of 49 taps, the layouts onnxruntime runs fast. Also
x ** 0.5 becomes a square root, and the slope features are averaged on 2 x 2 cells before they are
stacked. The same sums in another order: the shading moves by about 1e-6 (a grey level is 1/255),
which `check` measures on real terrain before anything is written. The metadata are kept, with
`graph` saying the graph was rewritten (a second run leaves the file as it is).
"""
import argparse
import glob
import os
import sys

import numpy as np
import onnx
from onnx import helper, numpy_helper

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from relief_shading_plugin.core.normalise import normalise_elevation  # noqa: E402

PHASES = 8           # columns folded into channels: onnxruntime's block of channels on AVX2
REWRITTEN = "graph"  # metadata key marking a rewritten file
MARK = "optimised by models/optimise_graph.py (polyphase blur on the crop)"
TOLERANCE = 1e-4     # shading units (1/255 is a grey level) the rewritten graph may differ by


class Graph:
    """The nodes of an ONNX graph by the tensors they make, with constants readable as arrays."""

    def __init__(self, model):
        self.model, self.graph = model, model.graph
        self.producer = {out: node for node in self.graph.node for out in node.output}
        self.initialiser = {i.name: i for i in self.graph.initializer}

    def node(self, tensor, op_type):
        node = self.producer.get(tensor)
        if node is None or node.op_type != op_type:
            raise ValueError(f"expected {op_type} to make {tensor}, found {node and node.op_type}: not the graph "
                             "training/export.py makes of the broad U-Net")
        return node

    def array(self, tensor):
        if tensor in self.initialiser:
            return numpy_helper.to_array(self.initialiser[tensor])
        return numpy_helper.to_array(self.node(tensor, "Constant").attribute[0].t)

    def consumers(self, tensor):
        return [node for node in self.graph.node if tensor in node.input]


def polyphase_weights(kernel, phases=PHASES):
    """The 1-D correlation with `kernel` as a convolution of `phases` channels (column j mod phases)
    over blocks of `phases` columns: out[r, J] = sum over c, s of w[r, c, s] * in[c, J + s]."""
    taps = -(-(len(kernel) + phases - 1) // phases)
    weights = np.zeros((phases, phases, 1, taps), np.float32)
    for r in range(phases):
        for c in range(phases):
            for s in range(taps):
                t = phases * s + c - r
                if 0 <= t < len(kernel):
                    weights[r, c, 0, s] = kernel[t]
    return weights


def _const(name, values, dtype=np.int64):
    return numpy_helper.from_array(np.asarray(values, dtype), name)


def _crop_border(g, crop_cols):
    """The border the output crop leaves on each side (the same on both axes and both ends)."""
    crop_rows = g.node(crop_cols.input[0], "Slice")
    borders = set()
    for node in (crop_rows, crop_cols):
        starts, ends = g.array(node.input[1]), g.array(node.input[2])
        borders |= {int(starts[0]), -int(ends[0])}
    if len(borders) != 1:
        raise ValueError(f"the output crop is not the same on every side: {borders}")
    return crop_rows, borders.pop()


def rewrite_tail(g):
    """Clip(crop(mix + blur(d))) -> Clip(crop(mix) + polyphase blur of d on the crop only)."""
    clip = g.producer[g.graph.output[0].name]
    if clip.op_type != "Clip":
        raise ValueError("the output is not clipped: not the graph training/export.py makes")
    crop_cols = g.node(clip.input[0], "Slice")
    crop_rows, border = _crop_border(g, crop_cols)
    total = g.node(crop_rows.input[0], "Add")
    vertical = g.node(total.input[1], "Conv")
    horizontal = g.node(vertical.input[0], "Conv")
    mix, difference = total.input[0], horizontal.input[0]
    kernel = g.array(horizontal.input[1]).ravel()
    if not np.allclose(kernel, g.array(vertical.input[1]).ravel()) or len(kernel) % 2 == 0:
        raise ValueError("the blur is not one centred separable kernel")
    reach = len(kernel) // 2
    # the crop widened to whole blocks of PHASES columns (tile sides are multiples of 32)
    wide = border - border % (PHASES // 2)
    if wide < reach:
        raise ValueError(f"the crop's border ({border}) is narrower than the blur's reach ({reach})")
    p, nodes = "/optimised/", []
    c = p + "constant_"
    inits = [_const(c + "region_starts", [border - reach, wide - reach]),
             _const(c + "region_ends", [reach - border, reach - wide]), _const(c + "axes", [2, 3]),
             _const(c + "crop_starts", [border, border]), _const(c + "crop_ends", [-border, -border]),
             _const(c + "cols_starts", [border - wide]), _const(c + "cols_ends", [wide - border]),
             _const(c + "col_axis", [3]), _const(c + "blocks", [0, 0, 0, -1, PHASES]), _const(c + "axis2", [2]),
             _const(c + "joined", [0, 0, 0, -1]),
             numpy_helper.from_array(polyphase_weights(kernel), c + "horizontal"),
             numpy_helper.from_array(np.tile(kernel.astype(np.float32).reshape(1, 1, -1, 1), (PHASES, 1, 1, 1)),
                                     c + "vertical")]
    n = lambda op, ins, out, **kw: nodes.append(helper.make_node(op, ins, [p + out], name=p + out, **kw)) or p + out
    region = n("Slice", [difference, c + "region_starts", c + "region_ends", c + "axes"], "region")
    blocks = n("Reshape", [region, c + "blocks"], "blocks")                    # N 1 R M 8
    phases = n("Transpose", [blocks], "phases", perm=[0, 4, 1, 2, 3])           # N 8 1 R M
    phases = n("Squeeze", [phases, c + "axis2"], "phases_4d")                   # N 8 R M
    across = n("Conv", [phases, c + "horizontal"], "across", kernel_shape=[1, len(polyphase_weights(kernel)[0, 0, 0])])
    down = n("Conv", [across, c + "vertical"], "down", kernel_shape=[len(kernel), 1], group=PHASES)
    down = n("Unsqueeze", [down, c + "axis2"], "down_5d")                       # N 8 1 H' M'
    down = n("Transpose", [down], "columns", perm=[0, 2, 3, 4, 1])              # N 1 H' M' 8
    blurred = n("Reshape", [down, c + "joined"], "blurred")                     # N 1 H' W'
    if wide < border:   # back to the crop's columns
        blurred = n("Slice", [blurred, c + "cols_starts", c + "cols_ends", c + "col_axis"], "blurred_crop")
    mix_crop = n("Slice", [mix, c + "crop_starts", c + "crop_ends", c + "axes"], "mix_crop")
    nodes.append(helper.make_node("Add", [mix_crop, blurred], [clip.input[0]], name=p + "shading"))
    dropped = {id(x) for x in (crop_cols, crop_rows, total, vertical, horizontal)}
    kept = [node for node in g.graph.node if id(node) not in dropped]
    at = kept.index(clip)
    g.graph.ClearField("node")
    g.graph.node.extend(kept[:at] + nodes + kept[at:])
    g.graph.initializer.extend(inits)


def square_roots(g):
    """x ** 0.5 -> sqrt(x)."""
    for node in g.graph.node:
        if node.op_type == "Pow" and g.array(node.input[1]).size == 1 and float(g.array(node.input[1])) == 0.5:
            node.op_type, node.name = "Sqrt", node.name + "_sqrt"
            del node.input[1]


def fold_light_mix(g):
    """The light mix, a 1 x 1 convolution of the stacked Lambert shadings (which onnxruntime computes
    for 8 channels), as the one shading it is: (p a + q b + c) / norm + bias, each light's weights of
    p and q summed. The shading lit from 315 degrees is taken from its own division, so the stack of
    the four lights at full resolution is no longer made (pool_parts averages them one by one)."""
    mix = next(node for node in g.graph.node if node.op_type == "Conv" and len(node.input) == 3
               and getattr(g.producer.get(node.input[0]), "op_type", None) == "Concat"
               and g.array(node.input[1]).shape[2:] == (1, 1) and g.array(node.input[1]).shape[0] == 1)
    lights = g.producer[mix.input[0]]
    weights, bias = g.array(mix.input[1]).ravel().astype(float), float(g.array(mix.input[2])[0])
    factors, constant, norms = {}, bias * 0, set()
    for weight, light in zip(weights, lights.input):
        division = g.node(light, "Div")
        norms.add(division.input[1])
        numerator = g.node(division.input[0], "Add")
        constant += weight * float(g.array(numerator.input[1]))
        difference = g.node(numerator.input[0], "Sub")
        for sign, product in ((1, difference.input[0]), (-1, difference.input[1])):
            mul = g.node(product, "Mul")
            factors[mul.input[0]] = factors.get(mul.input[0], 0.0) + sign * weight * float(g.array(mul.input[1]))
    if len(norms) != 1 or len(factors) != 2:
        raise ValueError("the lights are not Lambert shadings of one pair of gradients")
    p = "/optimised/mix_"
    (east, a), (north, b) = factors.items()
    inits = [numpy_helper.from_array(np.float32(v), p + name) for name, v in
             (("a", a), ("b", b), ("c", constant), ("bias", bias))]
    nodes = [helper.make_node("Mul", [east, p + "a"], [p + "east"], name=p + "east"),
             helper.make_node("Mul", [north, p + "b"], [p + "north"], name=p + "north"),
             helper.make_node("Add", [p + "east", p + "north"], [p + "sum"], name=p + "sum"),
             helper.make_node("Add", [p + "sum", p + "c"], [p + "numerator"], name=p + "numerator"),
             helper.make_node("Div", [p + "numerator", norms.pop()], [p + "lit"], name=p + "lit"),
             helper.make_node("Add", [p + "lit", p + "bias"], list(mix.output), name=p + "mix")]
    first_light = lights.input[0]
    for node in g.consumers(lights.output[0]):   # the light from 315 degrees, sliced off the stack
        if node.op_type == "Slice" and [int(g.array(x)[0]) for x in node.input[1:4]] == [0, 1, 1]:
            for consumer in g.consumers(node.output[0]):
                consumer.input[:] = [first_light if x == node.output[0] else x for x in consumer.input]
    at = list(g.graph.node).index(mix)
    g.graph.node.remove(mix)
    for i, node in enumerate(nodes):
        g.graph.node.insert(at + i, node)
    g.graph.initializer.extend(inits)


def _stacked(g, tensor, consumers=1):
    """The tensors stacked (nested Concats along the channels, each used only here) into `tensor`."""
    stack = g.producer.get(tensor)
    if stack is None or stack.op_type != "Concat" or len(g.consumers(tensor)) != consumers \
            or helper.get_attribute_value(stack.attribute[0]) != 1:
        return [tensor]
    return [part for x in stack.input for part in _stacked(g, x)]


def pool_parts(g):
    """AveragePool(Concat(parts)) -> Concat(AveragePool(part) for each part): the stacked slope
    features are averaged part by part, and only the quarter-size result is stacked."""
    for pool in [node for node in g.graph.node if node.op_type == "AveragePool"]:
        parts = _stacked(g, pool.input[0])
        if len(parts) == 1:
            continue
        attributes = {a.name: helper.get_attribute_value(a) for a in pool.attribute}
        pooled = [helper.make_node("AveragePool", [part], [f"{pool.output[0]}_part{i}"], name=f"{pool.name}_part{i}",
                                   **attributes) for i, part in enumerate(parts)]
        joined = helper.make_node("Concat", [x.output[0] for x in pooled], list(pool.output), name=pool.name + "_joined",
                                  axis=1)
        at = list(g.graph.node).index(pool)
        g.graph.node.remove(pool)
        for i, node in enumerate(pooled + [joined]):
            g.graph.node.insert(at + i, node)


def prune(g):
    """Drop the nodes and the weights whose tensors nothing uses (those the rewritten parts replaced)."""
    while True:
        used = {name for node in g.graph.node for name in node.input} | {o.name for o in g.graph.output}
        dead = [node for node in g.graph.node if not any(out in used for out in node.output)]
        if not dead:
            break
        for node in dead:
            g.graph.node.remove(node)
    for initialiser in [i for i in g.graph.initializer if i.name not in used]:
        g.graph.initializer.remove(initialiser)


def optimised(model):
    """A rewritten copy of `model` (an onnx ModelProto)."""
    copy = onnx.ModelProto()
    copy.CopyFrom(model)
    g = Graph(copy)
    rewrite_tail(g)
    g = Graph(copy)
    square_roots(g)
    fold_light_mix(g)
    prune(g)
    g = Graph(copy)
    pool_parts(g)
    prune(g)
    props = {p.key: p.value for p in copy.metadata_props}
    props[REWRITTEN] = MARK
    onnx.helper.set_model_props(copy, props)
    onnx.checker.check_model(copy)
    return copy


def real_tiles(model, count=3, dems=os.path.join(ROOT, "..", "shared", "data", "dems")):
    """Network inputs cut from the real DEMs: elevations normalised to k 0-1 over each DEM's range."""
    from osgeo import gdal
    gdal.UseExceptions()
    size = int({p.key: p.value for p in model.metadata_props}["input_tile_size"]) * 2
    for path in sorted(glob.glob(os.path.join(dems, "*.tif")))[:count]:
        z = gdal.Open(path).ReadAsArray().astype(np.float64)
        z = np.pad(z, [(0, max(0, size - s)) for s in z.shape], mode="reflect")[:size, :size]
        yield normalise_elevation(z, float(z.min()), float(z.max()))[None, None]


def check(before, after):
    """The largest difference between the two graphs' shadings on real tiles; raises beyond TOLERANCE."""
    import onnxruntime
    sessions = [onnxruntime.InferenceSession(m.SerializeToString(), providers=["CPUExecutionProvider"])
                for m in (before, after)]
    worst = 0.0
    for tile in real_tiles(before):
        a, b = (s.run(None, {s.get_inputs()[0].name: tile})[0] for s in sessions)
        if a.shape != b.shape:
            raise ValueError(f"the rewritten graph returns {b.shape}, the original {a.shape}")
        worst = max(worst, float(np.abs(a - b).max()))
    if worst > TOLERANCE:
        raise ValueError(f"the rewritten graph's shading differs by {worst:.2g} from the original's")
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("output", nargs="?")
    args = parser.parse_args()
    model = onnx.load(args.model)
    if any(p.key == REWRITTEN for p in model.metadata_props):
        print(f"{args.model} is already rewritten")
        return
    faster = optimised(model)
    worst = check(model, faster)
    onnx.save(faster, args.output or args.model)
    print(f"wrote {args.output or args.model}: shading within {worst:.1e} of the original on real tiles")


if __name__ == "__main__":
    main()
