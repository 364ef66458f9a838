"""The JavaScript of the interactive reports: plotly.js, shipped inside the ``plotly`` Python
package, written once beside the results (``DIR/assets/plotly.min.js``) or inlined into one page,
and the page's own small script (sortable and filterable tables, figures drawn from the JSON in
the page, the index's table and map linked both ways).

Nothing is fetched from the network: the pages load plotly.js from a relative ``src`` or carry it
inline, and plotly.js draws the figures here with no external resource (no map tiles, no MathJax,
no web fonts).
"""
from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

from ...errors import DataError
from ...files import atomic_path

#: The plotly.js file, relative to the folder holding the result folders.
ASSETS_FOLDER = "assets"
PLOTLY_FILE = "plotly.min.js"
#: Where an interactive page gets plotly.js: the shared file, or inside the page.
SHARED = "shared"
INLINE = "inline"
JAVASCRIPT_CHOICES = (SHARED, INLINE)
#: Asset files this process wrote or found current (the index and 20 reports check once).
_CHECKED: set = set()


@functools.cache
def plotly_js_bytes() -> bytes:
    """plotly.min.js as shipped in the installed ``plotly`` package (about 4.8 MB).

    Raises
    ------
    DataError
        If the ``plotly`` package (a dependency of twitchfit) is not installed or lacks the file.
    """
    from importlib import resources

    try:
        return (resources.files("plotly") / "package_data" / PLOTLY_FILE).read_bytes()
    except (ModuleNotFoundError, OSError) as error:
        raise DataError(f"plotly.js not found in the plotly package ({error}); "
                        "install it with: pip install plotly", field="plotly",
                        value=None) from None


def write_plotly_asset(folder) -> Path:
    """Write ``folder/assets/plotly.min.js`` unless the same bytes are there; return its path.

    Written atomically (:func:`twitchfit.files.atomic_path`): the file that exists is always
    whole, and a plotly upgrade replaces it.
    """
    path = Path(folder) / ASSETS_FOLDER / PLOTLY_FILE
    key = (str(path.resolve()), _stat_key(path))
    if key in _CHECKED:
        return path
    data = plotly_js_bytes()
    try:
        same = (path.is_file() and not path.is_symlink() and path.stat().st_size == len(data)
                and hashlib.sha256(path.read_bytes()).digest() == hashlib.sha256(data).digest())
    except OSError:
        same = False
    if not same:
        with atomic_path(path) as temporary:
            temporary.write_bytes(data)
    _CHECKED.add((str(path.resolve()), _stat_key(path)))
    return path


def _stat_key(path: Path):
    try:
        status = path.lstat()
    except OSError:
        return None
    return (status.st_ino, status.st_size, status.st_mtime_ns)


@dataclass(frozen=True)
class Scripts:
    """Where a page gets plotly.js from.

    Attributes
    ----------
    plotly_src : str or None
        Relative URL of the shared ``plotly.min.js`` (e.g. ``../assets/plotly.min.js``); None with
        ``inline``.
    inline : bool
        Carry plotly.js inside the page (a single file to e-mail, about 4.8 MB more).
    """

    plotly_src: str | None = None
    inline: bool = False

    def html(self) -> str:
        """The ``<script>`` elements of a page: plotly.js, then the page's own script."""
        if self.inline:
            source = plotly_js_bytes().decode("utf-8").replace("</script", "<\\/script")
            plotly = f"<script>{source}</script>"
        else:
            plotly = f'<script src="{self.plotly_src}"></script>'
        return plotly + f"<script>{PAGE_SCRIPT}</script>"


def shared(depth: int) -> Scripts:
    """The shared plotly.js of a page ``depth`` folders below the results folder (0: the index)."""
    return Scripts(plotly_src="../" * depth + f"{ASSETS_FOLDER}/{PLOTLY_FILE}")


#: The page's own script: figures from ``<script type="application/json" class="figure-data">``,
#: sortable tables (``table.sortable``: click a header), the index's filter and its linked figures
#: (every trace with ``meta: "fits"`` and ``customdata`` ``[name, link]``: hover highlights the
#: fit's row, click opens its report; a click on a row highlights its points on the map).
PAGE_SCRIPT = r"""
(function () {
  "use strict";
  function cellValue(row, column) {
    var cell = row.cells[column];
    if (!cell) { return ""; }
    var key = cell.getAttribute("data-sort");
    if (key === null) {
      var valued = cell.querySelector("[data-value]");
      key = cell.getAttribute("data-value") || (valued ? valued.getAttribute("data-value") : null);
    }
    if (key === null) { key = cell.textContent.trim(); }
    var number = parseFloat(key);
    return (!isNaN(number) && isFinite(key)) ? number : key.toLowerCase();
  }
  function sortTable(table, column, header) {
    var body = table.tBodies[0];
    var ascending = header.getAttribute("aria-sort") !== "ascending";
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (cell) {
      cell.removeAttribute("aria-sort");
    });
    header.setAttribute("aria-sort", ascending ? "ascending" : "descending");
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (first, second) {
      var a = cellValue(first, column), b = cellValue(second, column);
      var order;
      if (typeof a === "number" && typeof b === "number") { order = a - b; }
      else if (typeof a === "number") { order = -1; }
      else if (typeof b === "number") { order = 1; }
      else { order = a < b ? -1 : (a > b ? 1 : 0); }
      return ascending ? order : -order;
    });
    rows.forEach(function (row) { body.appendChild(row); });
  }
  function makeSortable(table) {
    if (!table.tHead || !table.tBodies.length) { return; }
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (header, column) {
      header.classList.add("sort-key");
      header.setAttribute("title", "click to sort");
      header.addEventListener("click", function () { sortTable(table, column, header); });
    });
  }
  function filterRows() {
    var table = document.getElementById("fits-table");
    if (!table) { return; }
    var words = (document.getElementById("fits-filter").value || "").toLowerCase().trim();
    var status = document.getElementById("status-filter").value;
    var shown = 0;
    Array.prototype.forEach.call(table.tBodies[0].rows, function (row) {
      var visible = (!words || row.textContent.toLowerCase().indexOf(words) >= 0) &&
        (!status || row.getAttribute("data-status") === status);
      row.style.display = visible ? "" : "none";
      shown += visible ? 1 : 0;
    });
    document.getElementById("fits-shown").textContent = shown + " shown";
  }
  function highlightRow(name) {
    var table = document.getElementById("fits-table");
    if (!table) { return; }
    Array.prototype.forEach.call(table.tBodies[0].rows, function (row) {
      row.classList.toggle("highlighted", row.getAttribute("data-fit") === name);
    });
  }
  function highlightPoint(name) {
    var map = document.getElementById("plot-fits-map");
    if (!map || !map.data) { return; }
    map.data.forEach(function (trace, number) {
      if (trace.meta !== "fits") { return; }
      var chosen = [];
      (trace.customdata || []).forEach(function (data, position) {
        if (data[0] === name) { chosen.push(position); }
      });
      window.Plotly.restyle(map, {selectedpoints: [chosen]}, [number]);
    });
  }
  function draw(element) {
    var data = document.getElementById(element.getAttribute("data-figure"));
    var figure = JSON.parse(data.textContent);
    var drawn = window.Plotly.newPlot(element, figure.data, figure.layout,
      {responsive: true, displaylogo: false});
    element.setAttribute("data-drawn", "pending");
    return drawn.then(function () { element.setAttribute("data-drawn", "yes"); });
  }
  function linkMap(map) {
    map.on("plotly_click", function (event) {
      var point = event.points[0];
      if (point && point.customdata && point.customdata[1]) {
        window.location.href = point.customdata[1];
      }
    });
    map.on("plotly_hover", function (event) {
      var point = event.points[0];
      if (point && point.customdata) { highlightRow(point.customdata[0]); }
    });
  }
  document.addEventListener("DOMContentLoaded", function () {
    Array.prototype.forEach.call(document.querySelectorAll("table.sortable"), makeSortable);
    var filter = document.getElementById("fits-filter");
    if (filter) {
      filter.addEventListener("input", filterRows);
      document.getElementById("status-filter").addEventListener("change", filterRows);
      filterRows();
    }
    var pending = [];
    Array.prototype.forEach.call(document.querySelectorAll("div.plot[data-figure]"),
      function (element) {
        pending.push(draw(element).then(function () {
          var linked = element.data.some(function (trace) { return trace.meta === "fits"; });
          if (linked) { linkMap(element); }
        }));
      });
    var table = document.getElementById("fits-table");
    if (table) {
      table.tBodies[0].addEventListener("click", function (event) {
        var row = event.target.closest("tr");
        if (!row || event.target.closest("a")) { return; }
        highlightRow(row.getAttribute("data-fit"));
        highlightPoint(row.getAttribute("data-fit"));
      });
    }
    Promise.all(pending).then(function () { document.body.setAttribute("data-plots", "drawn"); },
      function (error) { document.body.setAttribute("data-plots", "failed: " + error); });
  });
}());
"""
