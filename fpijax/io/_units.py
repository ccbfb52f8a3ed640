"""The units and long names of the outputs now live in :mod:`fpijax._units` (the result
containers of :mod:`fpijax.batch`, below io, label with them); importers of this module get
the same names."""

from fpijax._units import LONG_NAMES as LONG_NAMES
from fpijax._units import cf_unit as cf_unit
from fpijax._units import key_long_name as key_long_name
from fpijax._units import key_unit as key_unit
from fpijax._units import long_name as long_name
from fpijax._units import per_time as per_time
from fpijax._units import response_unit as response_unit
from fpijax._units import summary_unit as summary_unit
from fpijax._units import summary_units as summary_units
from fpijax._units import trace_long_name as trace_long_name
from fpijax._units import trace_unit as trace_unit
from fpijax._units import with_unit as with_unit
