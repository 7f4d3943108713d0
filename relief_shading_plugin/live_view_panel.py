"""The widgets of the live view's dock: the DEM, the model, the colours, the light, the terrain range
and the elevation unit, the four tone controls and water, each built from its entry in the core's
parameter table (label, range, default, help as tooltip), and the buttons and status line. It knows
nothing of shading: `changed` says a control moved, `values()` reads them as ShadeOptions' fields,
`colour_table()` the colour table chosen."""
from qgis.core import Qgis, QgsMapLayerProxyModel
from qgis.gui import QgsDoubleSpinBox, QgsFileWidget, QgsMapLayerComboBox
from qgis.PyQt.QtCore import QLocale, pyqtSignal
from qgis.PyQt.QtWidgets import (QComboBox, QFormLayout, QGroupBox, QHBoxLayout, QLabel, QLineEdit, QPushButton,
                                 QVBoxLayout, QWidget)

from .core import group, parameter_named, shipped_colour_tables

TONES = tuple(control.name for control in group("tone"))   # the tone controls, in the table's order
STEPS = {"azimuth": 15.0, "contrast": 0.1}   # the arrows' step; the others step by DEFAULT_STEP
DEFAULT_STEP = 0.05
NUMBER_FIELDS = ("k_min", "k_max", "z_factor")   # typed in: any digits, and empty for the default or automatic
# QGIS 3.34 moved the layer filters to Qgis; QGIS 4 drops the old names
FILTERS = Qgis.LayerFilter if hasattr(Qgis, "LayerFilter") else QgsMapLayerProxyModel.Filter
GREY = "grey"   # the plain grey shading, multiplied over the map (the shipped table "grey" draws the same greys)
TABLE_FILE = "table file…"   # the choice of a table of the user's, the file below
TABLE_FILES = "Colour tables (*.png *.csv);;All files (*)"


def _spin_box(parameter):
    """A number of the table that always has a value: its range, its steps, the value it shows left empty."""
    box = QgsDoubleSpinBox()
    box.setDecimals(parameter.decimals)
    box.setRange(parameter.minimum, parameter.maximum)
    box.setSingleStep(STEPS.get(parameter.name, DEFAULT_STEP))
    box.setValue(parameter.shown)
    box.setClearValue(parameter.shown)   # the clear button sets the table's value for "empty"
    box.setShowClearButton(True)
    return box


def _left_empty(name):
    """What a number field left empty stands for: the parameter's default, or the core's choice."""
    default = parameter_named(name).default
    return "automatic" if default is None else f"{default:g}"


def _number_field(name):
    """A number of the table typed in, any digits; left empty, its default or the core's choice."""
    field = QLineEdit()
    field.setPlaceholderText(_left_empty(name))
    field.setClearButtonEnabled(True)
    return field


def _read_number(text, name):
    """The number typed into a field (this locale's decimal sign or a point); for an empty field the
    parameter's default (None: the core chooses)."""
    text = text.strip()
    if not text:
        return parameter_named(name).default
    number, ok = QLocale().toDouble(text)
    if ok:
        return number
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{parameter_named(name).label}: {text!r} is not a number; leave it empty for "
                         f"{_left_empty(name)}.") from None


def _labelled(form, name, widget):
    parameter = parameter_named(name)
    label = QLabel(parameter.label)
    label.setWordWrap(True)
    for part in (label, widget):
        part.setToolTip(parameter.help)
    form.addRow(label, widget)
    return widget


def _table_file():
    """The file of a colour table of the user's, shown while TABLE_FILE is chosen."""
    widget = QgsFileWidget()
    widget.setFilter(TABLE_FILES)
    widget.setDialogTitle(parameter_named("colours").label)
    widget.setToolTip(parameter_named("colours").help)
    widget.setVisible(False)
    return widget


class LiveViewPanel(QWidget):
    changed = pyqtSignal()

    def __init__(self, model_names, parent=None):
        super().__init__(parent)
        layout = QVBoxLayout(self)
        source = QFormLayout()
        layout.addLayout(source)
        self.dem = _labelled(source, "input", QgsMapLayerComboBox())
        self.dem.setFilters(FILTERS.RasterLayer)
        self.model = _labelled(source, "model", QComboBox())
        self.model.addItems(list(model_names))
        self.colours = _labelled(source, "colours", QComboBox())
        self.colours.addItems([GREY, *(name for name in shipped_colour_tables() if name != GREY), TABLE_FILE])
        self.colour_file = _table_file()
        source.addRow(self.colour_file)

        light = self._group(layout, "Light and terrain")
        self.azimuth = _labelled(light, "azimuth", _spin_box(parameter_named("azimuth")))
        self.number_fields = {name: _labelled(light, name, _number_field(name)) for name in NUMBER_FIELDS}
        tone = self._group(layout, "Tone")
        self.tones = {name: _labelled(tone, name, _spin_box(parameter_named(name))) for name in TONES}
        water = self._group(layout, "Water")
        self.water = _labelled(water, "water", QgsMapLayerComboBox())
        self.water.setFilters(FILTERS.PolygonLayer)
        try:
            self.water.setAllowEmptyLayer(True, "none")   # QGIS 3.30 names the empty entry
        except TypeError:
            self.water.setAllowEmptyLayer(True)
        self.water.setCurrentIndex(0)   # none: water shades as the terrain does

        buttons = QHBoxLayout()
        self.save = QPushButton("Save as GeoTIFF…")
        self.save.setToolTip("Shades the view's extent on the view's cells, with these settings, into a GeoTIFF.")
        self.open_algorithm = QPushButton("Open in the algorithm…")
        self.open_algorithm.setToolTip("Opens the Neural hillshade algorithm (Swiss-style colour relief for a "
                                       "colour table) with the view's extent, cells and settings, to shade a "
                                       "larger area or the whole layer.")
        buttons.addWidget(self.save)
        buttons.addWidget(self.open_algorithm)
        layout.addLayout(buttons)
        self.status = QLabel("Open an elevation layer: the view shades what the map shows.")
        self.status.setWordWrap(True)
        layout.addWidget(self.status)
        layout.addStretch(1)

        for box in (self.azimuth, *self.tones.values()):
            box.valueChanged.connect(self.changed)
        for field in self.number_fields.values():
            field.textChanged.connect(self.changed)
        for combo in (self.model, self.water, self.colours):
            combo.currentIndexChanged.connect(self.changed)
        self.colours.currentIndexChanged.connect(
            lambda: self.colour_file.setVisible(self.colours.currentText() == TABLE_FILE))
        self.colour_file.fileChanged.connect(self.changed)

    @staticmethod
    def _group(layout, title):
        group = QGroupBox(title)
        form = QFormLayout(group)
        form.setRowWrapPolicy(QFormLayout.RowWrapPolicy.WrapLongRows)
        layout.addWidget(group)
        return form

    def values(self):
        """The light, terrain range, elevation unit and tone controls as ShadeOptions' fields; ValueError
        names a field that holds no number."""
        values = {"azimuth": self.azimuth.value()}
        values.update({name: _read_number(field.text(), name) for name, field in self.number_fields.items()})
        values.update({name: box.value() for name, box in self.tones.items()})
        return values

    def model_name(self):
        return self.model.currentText()

    def colour_table(self):
        """The colour table chosen, as the core's COLOURS reads it (a shipped table's name or a file), or
        None for the grey shading; ValueError where a file is to be chosen."""
        choice = self.colours.currentText()
        if choice == GREY:
            return None
        if choice != TABLE_FILE:
            return choice
        if not self.colour_file.filePath().strip():
            raise ValueError(f"{parameter_named('colours').label}: choose a PNG or CSV file of your own, or a "
                             "shipped table.")
        return self.colour_file.filePath().strip()
