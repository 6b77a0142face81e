# volscope_io: the volume readers (NRRD, MetaImage, NIfTI-1, InVesalius, raw) and the NRRD writer.
add_library(volscope_io STATIC
  volume_reader.cpp
  nrrd.cpp
  nrrd_writer.cpp
  metaimage.cpp
  nifti.cpp
  inv3.cpp
  raw.cpp
)
target_link_libraries(volscope_io PUBLIC volscope_core PRIVATE ZLIB::ZLIB LibArchive::LibArchive pugixml::pugixml)
