"""The algorithm inside QGIS as processing.run runs it, and the names a graphical model gives its outputs."""
from qgis.core import QgsProcessingFeedback


def run(parameters, feedback=None, algorithm="shade"):
    import processing
    return processing.run(f"neuralhillshade:{algorithm}", parameters, feedback=feedback or QgsProcessingFeedback())


def model_output(model, name):
    """The name under which a graphical model takes and returns its output `name`: QGIS 3.22 prefixes
    the id of the step that makes it ("shade:shading"), QGIS 3.40 and later do not ("shading") or join it
    with an underscore ("colour_relief", the output of a model of two steps)."""
    names = [output.name() for output in model.outputDefinitions()
             if name in (output.name().split(":")[-1], output.name().split("_", 1)[-1])]
    assert len(names) == 1, f"{name} among the model's outputs {[o.name() for o in model.outputDefinitions()]}"
    return names[0]
