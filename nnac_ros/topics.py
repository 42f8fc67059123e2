"""Topic names and message types of the network: a re-export of
:mod:`nnac_ros.interface`, where they are defined (with the other contracts between
the processes).  Kept so that ``from nnac_ros import topics as T`` goes on working."""
from __future__ import annotations

from .interface import (  # noqa: F401
                        CLOCK,
                        CLOCK_TOPIC,
                        CONTROLLER_DIAG,
                        CONTROLLER_INVALID,
                        CONTROLLER_RECORD,
                        CONTROLLER_RECORD_FIELDS,
                        CONTROLLER_SATURATED,
                        COUNTER_TOPICS,
                        DIAGNOSTIC_ARRAY,
                        DIAGNOSTICS,
                        FLOAT64,
                        FLOAT64_ARRAY,
                        PLANT_DIVERGED,
                        PLANT_INVALID_U,
                        PLANT_PERIOD_P99,
                        PLANT_RECORD,
                        PLANT_RECORD_TAIL,
                        PLANT_STALE,
                        PLANT_TIMING,
                        PROBE,
                        PROBE_ACK,
                        READY,
                        STATUS_TOPICS,
                        STRING,
                        YD,
                        YD_DERIV_FMT,
                        U,
                        Y,
                        network_topics,
                        plant_record_fields,
                        record_label,
                        reference_topics,
)
