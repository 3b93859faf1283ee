#pragma once
/// Which IDL type each flatsight topic carries, and that type's IDL text: what a recording needs to
/// describe its channels (MCAP schema encoding "omgidl", the text of the IDL file of idl/).

#include <string_view>
#include <vector>

namespace flatsight::dds {

/// One topic and its type.
struct TopicType {
  std::string_view topic;      ///< e.g. "flatsight/frames"
  std::string_view type_name;  ///< fully qualified, e.g. "flatsight::idl::Frame"
  std::string_view idl_file;   ///< e.g. "Frame.idl"
};

/// Every flatsight topic, in the order of docs/topics.md.
const std::vector<TopicType>& topic_types();

/// The entry of `topic`, or nullptr for a name that is not a flatsight topic.
const TopicType* topic_type_of(std::string_view topic);

/// The text of an IDL file of idl/ (embedded at build time), or empty for an unknown file name.
std::string_view idl_text(std::string_view idl_file);

}  // namespace flatsight::dds
