# volscope_io: reading and writing files. Volume readers (NRRD, MetaImage, NIfTI-1, InVesalius, DICOM, raw) and the NRRD
# writer; transfer-function presets (volscope JSON, 3D Slicer presets.xml), sessions, images (OpenImageIO).
# GDCM 3 (Debian libgdcm-dev): its CMake config exports gdcmMSFF (images, readers, writers) and the libraries
# below it; the config also names the gdcm tools (/usr/bin/gdcmdump ...), which libgdcm-tools provides.
find_package(GDCM 3.0 CONFIG REQUIRED)

add_library(volscope_io STATIC
  atomic_write.cpp
  child_process.cpp
  dicom.cpp
  dicom_structure.cpp
  image_io.cpp
  inv3.cpp
  metaimage.cpp
  nifti.cpp
  nrrd.cpp
  nrrd_writer.cpp
  preset_io.cpp
  progress_bar.cpp
  raw.cpp
  session_io.cpp
  session_scene.cpp
  volume_reader.cpp
)
target_link_libraries(volscope_io
  PUBLIC volscope_core volscope_render_options nlohmann_json::nlohmann_json
  PRIVATE ZLIB::ZLIB PkgConfig::LIBDEFLATE TBB::tbb LibArchive::LibArchive pugixml::pugixml OpenImageIO::OpenImageIO gdcmMSFF)
