"""Writes the JSON Schemas (draft 2020-12) of every `qcar ... --format json` document into
this folder: python3 docs/schema/make.py. The schemas are the documentation of the keys;
tests/json_schema.rs checks every command's output against them, so a key added to or
removed from an output without its schema fails the tests. Units: frequencies in Hz where
the key says `_hz`, poles and zeros (`re`, `im`) in rad/s, everything else SI."""
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
NUM = {"type": "number"}
INT = {"type": "integer", "minimum": 0}
STR = {"type": "string"}
BOOL = {"type": "boolean"}
NUM_OR_NULL = {"type": ["number", "null"]}
STR_OR_NULL = {"type": ["string", "null"]}


def obj(props, required=None, extra=False, description=None):
    o = {"type": "object", "properties": props,
         "required": sorted(props) if required is None else required,
         "additionalProperties": extra}
    if description:
        o["description"] = description
    return o


def arr(items, description=None):
    a = {"type": "array", "items": items}
    if description:
        a["description"] = description
    return a


def d(text, schema):
    return dict(schema, description=text)


HEADER = {
    "model": d("The model's name (its `model` statement).", STR),
    "case": d("The `case` it was evaluated under, or null.", STR_OR_NULL),
    "set": d("The `--set NAME=EXPR` overrides, NAME -> EXPR as written.",
             {"type": "object", "additionalProperties": STR}),
}
EXTREMUM = obj({
    "frequency_hz": NUM, "magnitude": NUM,
    "db": d("20 log10 magnitude; null where the magnitude is 0.", NUM_OR_NULL),
    "singular": d("An undamped pole (peak) or exact zero (notch) at this frequency.", BOOL),
})
EXTREMA = arr(EXTREMUM)
POLE = obj({
    "re": d("Re s, rad/s.", NUM), "im": d("Im s >= 0, rad/s.", NUM),
    "natural_frequency_hz": d("|s| / 2 pi.", NUM),
    "damped_frequency_hz": d("Im s / 2 pi.", NUM),
    "damping_ratio": d("-Re s / |s|.", NUM),
})
ZERO = obj({"re": d("rad/s", NUM), "im": d("rad/s", NUM),
            "frequency_hz": d("|s| / 2 pi.", NUM)})
NEAR_PAIR = obj({"zero": ZERO, "pole": ZERO, "separation": d("|z - p| / |p|.", NUM)})
ERROR = obj({"error": STR}, description="An analysis that could not run, and why.")
MODE = obj({
    "frequency_hz": NUM,
    "shape": d("Mass-normalised shape, coordinate -> amplitude.",
               {"type": "object", "additionalProperties": NUM}),
    "modal_mass": NUM,
    "participation": d("Input -> participation factor.",
                       {"type": "object", "additionalProperties": NUM}),
    "kinetic_energy_fraction": d("Element -> its share of the mode's kinetic energy.",
                                 {"type": "object", "additionalProperties": NUM}),
})
SWEEP = obj({"from_hz": NUM, "to_hz": NUM, "points": INT,
             "spacing": {"enum": ["log", "lin"]}})
ROAD = obj({"class": STR_OR_NULL, "gd0_m3": NUM, "n0_cycles_per_m": NUM, "waviness": NUM})
BAND = d("[lo, hi] in Hz; hi is \"inf\" for an open band.",
         {"type": "array", "prefixItems": [NUM, {"type": ["number", "string"]}],
          "minItems": 2, "maxItems": 2})
SHARD = obj({"index": d("K of K/N, 1-based.", INT), "count": d("N of K/N.", INT),
             "first": d("1-based index of the shard's first item.", INT),
             "last": d("1-based index of its last item (first - 1 when empty).", INT),
             "total": d("Items in the whole job.", INT),
             "job": d("What was split, so that `qcar merge` tells jobs apart.", STR)},
            description="Which block of the grid or values this shard holds (`--shard`).")
FORM = d("A linear form, coordinate -> coefficient.",
         {"type": "object", "additionalProperties": NUM})


def doc(title, description, props, required=None):
    p = dict(HEADER)
    p.update(props)
    s = obj(p, required=required if required is not None else sorted(p))
    s = {"$schema": "https://json-schema.org/draft/2020-12/schema",
         "$id": f"https://qcar.invalid/schema/{title}.schema.json",
         "title": f"qcar {title} --format json", "description": description, **s}
    return s


SCHEMAS = {}

SCHEMAS["check"] = doc("check", "What the model is made of, in SI units.", {
    "description": STR_OR_NULL,
    "n_free": INT, "n_prescribed": INT,
    "coordinates": arr(obj({"name": STR, "kind": {"enum": ["mass", "node", "input"]},
                            "motion": {"enum": ["translation", "rotation"]}, "free": BOOL})),
    "elements": arr(obj({"name": STR, "kind": STR, "coefficient": NUM,
                         "coefficient_unit": STR, "loss": NUM, "d": FORM})),
    "inputs": arr({"oneOf": [
        obj({"name": STR, "kind": {"const": "displacement"}, "at": STR}),
        obj({"name": STR, "kind": {"const": "force"}, "d": FORM})]}),
    "delayed": arr(obj({"name": STR, "follows": STR, "delay_s": NUM})),
    "outputs": arr({"oneOf": [
        obj({"name": STR, "kind": {"enum": ["displacement", "velocity", "acceleration"]},
             "d": FORM}),
        obj({"name": STR, "kind": {"const": "force"}, "element": STR})]}),
    "sweep": SWEEP,
    "params": arr(obj({"name": STR, "value": NUM, "unit": STR,
                       "from": {"enum": ["default", "case", "set"]}})),
    "lets": arr(obj({"name": STR, "value": NUM, "unit": STR})),
    "cases": arr(STR),
    "warnings": arr(obj({"message": STR, "text": d("file:line:col: warning: message", STR)})),
})

CHANNEL = obj({
    "output": STR, "input": STR,
    "zeros": {"oneOf": [arr(ZERO), ERROR]},
    "identically_zero": BOOL,
    "notes": arr(STR),
    "peaks": EXTREMA, "notches": EXTREMA,
    "ends": d("|T| at the first and last frequency of the sweep.",
              {"type": "array", "items": {"oneOf": [
                  obj({"frequency_hz": NUM, "magnitude": NUM, "db": NUM_OR_NULL}),
                  {"type": "null"}]}, "minItems": 2, "maxItems": 2}),
})
SCHEMAS["analyze"] = doc("analyze", "The one-screen summary: poles, modes, and per channel "
                         "the zeros, refined peaks and notches.", {
    "description": STR_OR_NULL,
    "counts": obj({k: INT for k in ["free", "masses", "nodes", "prescribed", "elements",
                                    "inputs", "outputs"]}),
    "sweep": SWEEP,
    "poles": {"oneOf": [arr(POLE), ERROR]},
    "modes": {"oneOf": [arr(MODE), ERROR, {"type": "null"}]},
    "channels": arr(CHANNEL),
})

SCHEMAS["frf"] = doc("frf", "The frequency response of each output to each input.", {
    "shard": SHARD,
    "frequency_hz": arr(NUM),
    "responses": arr(obj({"output": STR, "input": STR,
                          "re": arr(NUM), "im": arr(NUM)})),
}, required=sorted(["model", "case", "set", "frequency_hz", "responses"]))

SCHEMAS["poles"] = doc("poles", "Roots of det(s^2 M + s C + K), one of each conjugate pair "
                       "(Im >= 0). With --lowest K: the K of smallest |s| and the method.", {
    "poles": arr(POLE), "lowest": INT, "method": STR,
}, required=["case", "model", "poles", "set"])

SCHEMAS["zeros"] = doc("zeros", "The zeros (antiresonances) of one channel.", {
    "output": STR, "input": STR, "zeros": arr(ZERO), "identically_zero": BOOL,
    "cancelled": d("Pole-zero pairs closer than the cancellation tolerance.", arr(NEAR_PAIR)),
    "near_pole": d("Zeros nearly cancelled by a pole.", arr(NEAR_PAIR)),
})

SCHEMAS["modes"] = doc("modes", "Undamped modes of (Re K, M). With --lowest K: the K lowest "
                       "and the method.", {
    "modes": arr(MODE), "lowest": INT, "method": STR,
}, required=["case", "model", "modes", "set"])

RESP = obj({"output": STR, "input": STR, "peaks": EXTREMA, "notches": EXTREMA})
SCHEMAS["peaks"] = doc("peaks", "Refined peaks and notches of each response; with one "
                       "response its keys are also at the top level.", {
    "output": STR, "input": STR, "peaks": EXTREMA, "notches": EXTREMA,
    "responses": arr(RESP),
}, required=["case", "model", "responses", "set"])

SIDE = obj(dict(HEADER, label=d("MODEL or MODEL@CASE", STR)))
RATIO = {"oneOf": [obj({"frequency_hz": NUM, "ratio": NUM_OR_NULL, "db": NUM_OR_NULL,
                        "unbounded": BOOL, "cause": STR_OR_NULL}), {"type": "null"}]}
SCHEMAS["compare"] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://qcar.invalid/schema/compare.schema.json",
    "title": "qcar compare --format json",
    "description": "Where model A's |T| is below model B's; `a` and `b` each carry their "
                   "model, case and overrides.",
    **obj({
        "a": SIDE, "b": SIDE, "channel": STR,
        "better": arr(arr(NUM)), "factor": NUM, "factor_bands": arr(arr(NUM)),
        "max_ratio": RATIO, "min_ratio": RATIO,
        "singular": arr(obj({"frequency_hz": NUM, "unbounded": BOOL, "cause": STR_OR_NULL})),
        "classified": BOOL,
        "ride": obj({"road": ROAD, "speed_m_s": NUM, "band_hz": BAND,
                     "outputs": arr(obj({"name": STR, "unit": STR, "weighting": STR_OR_NULL,
                                         "rms_a": NUM, "rms_b": NUM, "ratio": NUM_OR_NULL}))}),
    }, required=["a", "b", "better", "channel", "classified", "factor", "factor_bands",
                 "max_ratio", "min_ratio", "singular"]),
}

BEFORE_AFTER = obj({"peaks": EXTREMA, "notches": EXTREMA})
SCHEMAS["tune"] = doc("tune", "The param value that puts a zero or pole at a frequency "
                      "(zero_hz / pole_hz) or the largest |T| in a band at a level (peak_db).", {
    "param": STR, "value": NUM, "start": NUM,
    "zero_hz": NUM, "pole_hz": NUM, "target_hz": NUM,
    "peak_db": NUM, "target_db": NUM, "peak_hz": NUM, "band_hz": BAND,
    "channel": STR, "evaluations": INT, "before": BEFORE_AFTER, "after": BEFORE_AFTER,
}, required=["after", "before", "case", "channel", "evaluations", "model", "param", "set",
             "start", "value"])

ERR_OR = lambda s: {"oneOf": [s, ERROR]}
EXT_OR_NULL = {"oneOf": [EXTREMUM, {"type": "null"}]}
SCHEMAS["sweep"] = doc("sweep", "A parameter study: per value of the param, the metrics asked "
                       "for (--metric).", {
    "param": STR, "values": d("How many values the whole study has.", INT),
    "shard": SHARD,
    "rows": arr(obj({
        "index": d("0-based index of the value in the whole study.", INT), "value": NUM,
        "low_peak": EXT_OR_NULL, "max": EXT_OR_NULL, "peaks": EXTREMA, "notches": EXTREMA,
        "zeros_hz": ERR_OR(arr(NUM)),
        "poles": ERR_OR(arr(obj({"natural_frequency_hz": NUM, "zeta": NUM}))),
        "ride": arr(obj({"name": STR, "rms": NUM, "unit": STR, "weighting": STR_OR_NULL})),
    }, required=["index", "value"])),
    "ride": obj({"road": ROAD, "speed_m_s": NUM_OR_NULL, "band_hz": BAND}),
}, required=["case", "model", "param", "rows", "set", "values"])

RIDE_ONE = obj(dict(HEADER, road=ROAD, speed_m_s=NUM, band_hz=BAND, outputs=arr(obj({
    "name": STR, "rms": NUM, "unit": STR, "weighting": STR_OR_NULL,
    "comfort": d("ISO 2631-1 comfort reaction of a weighted RMS.", STR_OR_NULL)}))))
SCHEMAS["ride"] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://qcar.invalid/schema/ride.schema.json",
    "title": "qcar ride --format json",
    "description": "RMS of the outputs on an ISO 8608 road: one document for one speed, an "
                   "array of them (one per speed) for several.",
    "oneOf": [RIDE_ONE, arr(RIDE_ONE)],
}

SCHEMAS["matrices"] = doc("matrices", "The assembled matrices, dense (K = K_re + i K_im).", {
    "coordinates": arr(obj({"index": INT, "name": STR, "kind": STR, "free": BOOL})),
    "n_free": INT,
    "M": arr(arr(NUM)), "C": arr(arr(NUM)), "K_re": arr(arr(NUM)), "K_im": arr(arr(NUM)),
    "inputs": arr(obj({"name": STR, "kind": STR, "column": arr(NUM)})),
})

SCHEMAS["state-space"] = doc(
    "state-space",
    "qcar matrices --format state-space: the real descriptor system E x' = A x + B u, "
    "y = C x + D u of a lossless model, dense row-major, SI units (docs/analyses.md, "
    "'The descriptor state space').", {
        "form": {"const": "descriptor"},
        "equations": STR,
        "states": d("x:NAME, v:NAME per free coordinate, then a:NAME, u:IN, u':IN, u'':IN "
                    "as needed.", arr(STR)),
        "inputs": arr(STR),
        "outputs": arr(STR),
        "E": d("states x states.", arr(arr(NUM))),
        "A": d("states x states.", arr(arr(NUM))),
        "B": d("states x inputs.", arr(arr(NUM))),
        "C": d("outputs x states.", arr(arr(NUM))),
        "D": d("outputs x inputs.", arr(arr(NUM))),
    })
SCHEMAS["state-space"]["title"] = "qcar matrices --format state-space"

SNAP_ROOT = obj({"re": d("rad/s", NUM), "im": d("rad/s", NUM)})
SNAP_EXT = obj({"frequency_hz": NUM, "magnitude": NUM})
SCHEMAS["snapshot"] = doc("snapshot", "A file of `qcar snapshot --update` (not printed: "
                          "written as DIR/FILE.json or DIR/FILE@CASE.json).", {
    "version": d("The snapshot format; a file of another version is refused.", {"const": 1}),
    "sweep": SWEEP,
    "poles": arr(SNAP_ROOT),
    "modes_hz": arr(NUM),
    "channels": arr(obj({"channel": d("OUTPUT / INPUT", STR),
                         "zeros": d("null for a model with delayed inputs (no polynomial "
                                    "zeros)", {"oneOf": [arr(SNAP_ROOT), {"type": "null"}]}),
                         "peaks": arr(SNAP_EXT), "notches": arr(SNAP_EXT)})),
})

if __name__ == "__main__":
    for name, schema in SCHEMAS.items():
        with open(os.path.join(HERE, f"{name}.schema.json"), "w") as fh:
            json.dump(schema, fh, indent=2)
            fh.write("\n")
    print(f"wrote {len(SCHEMAS)} schemas to {HERE}")
