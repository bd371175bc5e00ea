"""The use cases, what REST, the console and the CLI all do: teaching sessions
(:mod:`.teaching`), the library of saved paths, cell setups and exports (:mod:`.library`),
the inspection and its reports (:mod:`.inspection`), the calibration versions
(:mod:`.calibrations`) and their guided capture (:mod:`.captures`), and the archive
batch (:mod:`.batch`). Routes and the console bridge only translate to them."""
