flatsight_add_test(NAME unit_stripe_akima SOURCES akima_test.cpp LIBS flatsight::stripe)
flatsight_add_test(NAME unit_stripe_linking SOURCES linking_test.cpp LIBS flatsight::stripe)
flatsight_add_test(NAME unit_stripe_extractor SOURCES extractor_test.cpp LIBS flatsight::stripe)
