//! VTK XML output (ParaView): particle frames, line cells, surfaces and the `.pvd` index.
