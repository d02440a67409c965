//! SCIP 2.0 (Hokuyo URG-04LX). Not built yet.
